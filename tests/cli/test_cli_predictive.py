"""``--controller predictive`` through every command: run, export-ssp, sweep, reference, reproduce."""

import csv
import json

import numpy as np
import pytest

from controller import NominalHopper
from cosim.cli import main

NOMINAL = NominalHopper()


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def _columns(path) -> dict[str, np.ndarray]:
    with open(path) as stream:
        rows = list(csv.reader(stream))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def test_run_and_its_ssp_give_the_same_numbers(tmp_path, build_env, capsys):
    assert main(["run", "drop", "--controller", "predictive", "--output", str(tmp_path / "run.csv")]) == 0
    assert main(["export-ssp", "--controller", "predictive", "--scenario", "drop", "--output", str(tmp_path / "p.ssp")]) == 0
    assert main(["run", "--system", str(tmp_path / "p.ssp"), "--output", str(tmp_path / "ssp.csv")]) == 0
    direct, packed = _columns(tmp_path / "run.csv"), _columns(tmp_path / "ssp.csv")
    assert direct.keys() == packed.keys() and "controller.body_height_estimate" in direct
    for name in direct:
        np.testing.assert_array_equal(direct[name], packed[name], err_msg=name)
    error = np.abs(direct["plant.body_height"] - NOMINAL.body_height_array(direct["time"])).max()
    assert error < 0.012  # the drop, rejected (the thesis law: 18 mm at this step, 38 mm continuous)


def test_sweep_of_steps_compares_with_the_law_sampled_alike(tmp_path, build_env, capsys):
    out = tmp_path / "sens"
    assert main(["sweep", "soft", "--controller", "predictive", "--step-sizes", "2e-3", "1e-3", "--processes", "1",
                 "--out-dir", str(out)]) == 0
    assert "the reference samples and holds this law at each step too" in capsys.readouterr().out
    rows = list(csv.DictReader(open(out / "sensitivity.csv")))
    assert len(rows) == 2
    for row in rows:
        # The exact plant against the reference's Radau solution of the same sampled system.
        assert float(row["max_body_error_mm"]) < 1e-6 and row["disturbance_rejected"] == "1"


def test_reference_runs_the_law_at_the_given_hold(tmp_path, capsys):
    assert main(["reference", "undisturbed", "--controller", "predictive", "--step-size", "2e-3",
                 "--output", str(tmp_path / "ref.csv")]) == 0
    ref = _columns(tmp_path / "ref.csv")
    torque = ref["controller.motor_torque"]
    # Held over 2 ms: between sample instants (every 4th grid point of 0.5 ms) it does not change.
    grid = ref["time"]
    samples = np.isclose(np.mod(grid + 1e-12, 2e-3), 0.0, atol=1e-9)
    changes = np.flatnonzero(np.diff(torque) != 0.0) + 1
    assert len(changes) > 100 and samples[changes].all()


def test_reproduce_with_one_controller_and_a_wrong_name(tmp_path, build_env, capsys):
    # As the installed program (the README's `reproduce` reads the session's in-process run).
    import os
    import subprocess

    from support.commands import console

    done = subprocess.run([console(), "reproduce", "--controller", "predictive", "--no-sweep", "--out-dir", str(tmp_path / "r")],
                          env=os.environ.copy(), capture_output=True, text=True)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    data = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert list(data["claims"]) == ["predictive"] and "targets" not in data
    assert main(["reproduce", "--controller", "predictiv", "--out-dir", str(tmp_path / "x")]) == 2
    assert "did you mean 'predictive'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_jacobi_tells_the_law_its_measurements_are_late():
    """``run --coupling jacobi`` (and the parallel container of export-fmu) set the predictive
    law's ``measurement_delay_steps`` to 1 unless the user set it; Gauss-Seidel leaves it 0."""
    from cosim.hopper.measurements import date_measurements
    from cosim.hopper.systems import prepare_system

    def delay(system):
        return dict(system.component("controller").start).get("measurement_delay_steps")

    assert delay(prepare_system("drop", "predictive", coupling="jacobi")) == 1
    assert delay(prepare_system("drop", "predictive")) is None
    kept = prepare_system("drop", "predictive", coupling="jacobi", assignments=["controller.measurement_delay_steps=0"])
    assert delay(kept) == 0
    assert delay(prepare_system("drop", "force", coupling="jacobi")) is None  # the thesis law has no such parameter
    system = prepare_system("drop", "predictive")
    assert date_measurements(system, "gauss-seidel") is system


def test_under_jacobi_it_still_rejects_the_drop(tmp_path, build_env):
    assert main(["run", "drop", "--controller", "predictive", "--coupling", "jacobi", "--output", str(tmp_path / "j.csv")]) == 0
    run = _columns(tmp_path / "j.csv")
    assert np.abs(run["plant.body_height"] - NOMINAL.body_height_array(run["time"])).max() < 0.010
    assert np.abs(run["controller.body_height_estimate"] - run["plant.body_height"]).max() < 2e-5
