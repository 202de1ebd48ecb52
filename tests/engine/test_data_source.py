"""Recorded signals as a component: a run's own result file replayed into another run gives the
recorded run's values bit for bit; interpolation, holding and every bad file say what they do."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cosim.cli import main
from cosim.engine.master import Master
from cosim.errors import StepFailedError, SystemDescriptionError
from cosim.system.spec import load_system

REPLAY = """
[experiment]
step = 1e-3
{experiment}

# Declared first: the order still steps it after the plant (see cosim/fmi/data_source.py).
[[components]]
name = "recorded"
fmu = "data:{data}"
{recorded}

[[components]]
name = "plant"
fmu = "builtin:HopperPlant"

[[components]]
name = "ground"
fmu = "builtin:Ground"
start = {{ scenario = "soft" }}


[[connections]]
from = "plant.in_contact"
to = "ground.in_contact"

[[connections]]
from = "plant.toe_height"
to = "ground.toe_height"

[[connections]]
from = "ground.ground_height"
to = "plant.ground_height"

[[connections]]
from = "ground.ground_compliance"
to = "plant.ground_compliance"

[[connections]]
from = "recorded.{signal}"
to = "plant.motor_torque"
"""


@pytest.fixture(autouse=True)
def build_dir(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def replay_system(tmp_path, data, experiment="", recorded="", signal="controller.motor_torque"):
    path = tmp_path / "replay.toml"
    path.write_text(REPLAY.format(data=data, experiment=experiment, recorded=recorded, signal=signal))
    return path


def _columns(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return {name: [row[i] for row in rows[1:]] for i, name in enumerate(rows[0])}


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_a_recorded_torque_replayed_into_the_plant_gives_the_recorded_run_bit_for_bit(tmp_path, suffix):
    assert main(["run", "soft", "--controller", "force", "--output", str(tmp_path / f"soft{suffix}")]) == 0
    assert main(["run", "soft", "--controller", "force", "--output", str(tmp_path / "soft_text.csv")]) == 0
    assert main(["run", "--system", str(replay_system(tmp_path, f"soft{suffix}")), "--output", str(tmp_path / "replay.csv")]) == 0
    recorded, replayed = _columns(tmp_path / "soft_text.csv"), _columns(tmp_path / "replay.csv")
    plant = [name for name in recorded if name.startswith("plant.")]
    assert plant and all(replayed[name] == recorded[name] for name in plant)  # the same bytes, column by column
    assert replayed["recorded.controller.motor_torque"] == recorded["controller.motor_torque"]


def _signal(tmp_path, name, times, values):
    path = tmp_path / name
    path.write_text("time,u\n" + "".join(f"{t!r},{v!r}\n" for t, v in zip(times, values)))
    return path


def _one_source(tmp_path, data, experiment="stop = 0.3", start=""):
    path = tmp_path / "one.toml"
    path.write_text(f'[experiment]\nstep = 0.05\n{experiment}\n\n[[components]]\nname = "s"\nfmu = "data:{data}"\n{start}\n')
    return load_system(path)


def test_previous_value_by_default_and_linear_when_asked(tmp_path):
    _signal(tmp_path, "ramp.csv", [0.0, 0.1, 0.2, 0.3], [0.0, 1.0, 2.0, 3.0])
    held = Master(_one_source(tmp_path, "ramp.csv")).run()
    assert list(held["s.u"]) == [0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0]
    linear = Master(_one_source(tmp_path, "ramp.csv", start='start = { interpolation = "linear" }')).run()
    assert np.allclose(linear["s.u"], 10 * linear.time, atol=1e-12)


def test_a_run_that_outlasts_the_data_is_refused_unless_told_to_hold(tmp_path, capsys):
    _signal(tmp_path, "short.csv", [0.0, 0.1, 0.2], [1.0, 2.0, 3.0])
    with pytest.raises(StepFailedError) as refused:
        Master(_one_source(tmp_path, "short.csv")).run()
    assert refused.value.refusal() and "the run lasts to 0.3 s, the data of short.csv ends at 0.2 s" in str(refused.value)
    assert 's.after_end = "hold"' in str(refused.value)
    held = Master(_one_source(tmp_path, "short.csv", start='start = { after_end = "hold" }')).run()
    assert held["s.u"][-1] == 3.0 and held.complete


def test_data_that_covers_the_run_to_the_last_sample_is_accepted_and_a_late_start_refused(tmp_path):
    """The edges: a run that ends exactly on the last sample, and one that starts exactly on
    the first, run; one that starts before the data is refused at its start, naming both times."""
    from cosim.errors import ComponentError

    _signal(tmp_path, "exact.csv", [0.1, 0.2, 0.3], [1, 2, 3])  # integers, replayed as floats
    exact = Master(_one_source(tmp_path, "exact.csv", experiment="start = 0.1\nstop = 0.3")).run()
    assert exact.complete and list(exact["s.u"]) == [1.0, 1.0, 2.0, 2.0, 3.0]
    assert all(isinstance(value, float) for value in exact["s.u"])
    with pytest.raises(ComponentError) as refused:
        Master(_one_source(tmp_path, "exact.csv", experiment="start = 0.05\nstop = 0.3")).run()
    assert (refused.value.call, refused.value.time) == ("exitInitializationMode", 0.05)
    assert "the run starts at 0.05 s, before the data of exact.csv, which starts at 0.1 s" in str(refused.value)


@pytest.mark.parametrize("content, fragment", [
    ("time,u\n0,1\n0.2,2\n0.1,3\n", "the time column must increase; row 3 has t = 0.1 s after t = 0.2 s"),
    ("t,u\n0,1\n", "the first column must be 'time'"),
    ("# INCOMPLETE: the run stopped early\ntime,u\n0,1\n", "marked incomplete"),
    ("time\n0\n0.1\n", "no signal to replay"),
])
def test_a_bad_file_is_named_with_what_is_wrong(tmp_path, content, fragment):
    (tmp_path / "bad.csv").write_text(content)
    with pytest.raises(SystemDescriptionError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        Master(_one_source(tmp_path, "bad.csv"))


def test_a_missing_signal_is_named_with_the_nearest(tmp_path, capsys):
    assert main(["run", "soft", "--controller", "force", "--output", str(tmp_path / "soft.csv")]) == 0
    system = replay_system(tmp_path, "soft.csv", signal="controller.motor_torqe")
    assert main(["run", "--system", str(system), "--output", str(tmp_path / "x.csv")]) == 2
    assert "did you mean 'controller.motor_torque'?" in capsys.readouterr().err


def test_an_ssp_or_a_container_refuses_recorded_data_clearly(tmp_path, capsys):
    assert main(["run", "soft", "--controller", "force", "--output", str(tmp_path / "soft.csv")]) == 0
    system = replay_system(tmp_path, "soft.csv")
    assert main(["export-ssp", str(system), "--output", str(tmp_path / "x.ssp")]) == 2
    assert "recorded is recorded data" in capsys.readouterr().err and not (tmp_path / "x.ssp").exists()
    assert main(["export-fmu", str(system), "--output", str(tmp_path / "x.fmu")]) == 2
    assert "the container cannot hold" in capsys.readouterr().err
