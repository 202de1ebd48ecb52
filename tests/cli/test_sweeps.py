"""Sweeps: step-size sensitivity, grids and terrains, on local processes and on Dask."""

import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.studies.executors import LocalExecutor, bundle_fmus
from cosim.studies.grid import grid_study
from cosim.studies.sensitivity import observed_order, sensitivity_study

HALVINGS = [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4]


@pytest.fixture(scope="module")
def bundle(built_fmus):
    return bundle_fmus(list(built_fmus.values()))


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def check_convergence(study):
    rows = sorted(study["rows"], key=lambda r: -r["step_size"])
    rms = [r["rms_body_error_mm"] for r in rows]
    assert all(a > b for a, b in zip(rms, rms[1:])), rms
    # First order: the controller's torque is held over each step (zero-order hold), so the
    # torque error is O(h), and the plant adds no error of its own. Each touchdown also falls
    # somewhere inside a step, which adds an O(h^2) term whose size depends on that phase; it
    # scatters the order of single halvings (0.3 to 1.8 seen) but not the fit over the range.
    # Band: 0.8 to 1.4.
    assert 0.8 < study["order_rms"] < 1.4, study["order_rms"]


@pytest.mark.parametrize("scenario", ["undisturbed", "soft"])
def test_error_falls_with_the_step_at_first_order(bundle, scenario):
    with LocalExecutor(bundle, processes=2) as executor:
        study = sensitivity_study(scenario, "force", HALVINGS, executor)
    check_convergence(study)
    for row in study["rows"]:
        assert row["wall_time_s"] > 0 and row["hop_count_difference"] == 0


def test_a_sampled_laws_study_measures_the_chain_alone_below_the_bound_docs_studies_quotes(bundle):
    # The predictive law's reference samples and holds it at each step: what is left is the
    # solvers' rounding, which docs/studies.md quotes as a bound (below 1e-6 mm).
    with LocalExecutor(bundle, processes=2) as executor:
        study = sensitivity_study("soft", "predictive", [2e-3, 1e-3], executor)
    assert study["sampled_reference"]
    for row in study["rows"]:
        assert row["max_body_error_mm"] < 1e-6 and row["rms_body_error_mm"] < 1e-6, row


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["undisturbed", "soft"])
def test_error_falls_with_the_step_down_to_60_microseconds(bundle, scenario):
    with LocalExecutor(bundle, processes=2) as executor:
        study = sensitivity_study(scenario, "force", HALVINGS + [1.25e-4, 6.25e-5], executor)
    check_convergence(study)


def test_observed_order_is_the_fitted_slope():
    assert observed_order([1e-3, 2e-3, 4e-3], [1.0, 2.0, 4.0]) == pytest.approx(1.0)
    assert observed_order([1e-3, 2e-3], [1.0, 4.0]) == pytest.approx(2.0)


def test_an_order_is_not_claimed_from_two_steps_or_from_errors_that_do_not_fall():
    from cosim.studies.sensitivity import format_order, order_caveat

    assert order_caveat([1e-3, 2e-3], [1.0, 2.0]) == "2 step sizes; a slope needs at least three"
    assert order_caveat([1e-3, 2e-3, 4e-3], [1.0, 2.0, 4.0], [3.0, 2.0, 1.0]) == "the errors do not fall as the step shrinks"
    assert order_caveat([1e-3, 2e-3, 4e-3], [1.0, 2.0, 4.0], [1.0, 2.0, 4.0]) is None
    assert format_order({"order_caveat": "x", "order_rms": -0.55, "order_max": -0.8}) == "cannot be estimated from these runs (x)"
    assert format_order({"order_caveat": None, "order_rms": 1.014, "order_max": 0.97}) == "1.01 (RMS), 0.97 (max)"


def test_two_step_sweep_says_the_order_cannot_be_estimated(tmp_path, build_env, capsys):
    assert main(["sweep", "drop", "--step-sizes", "2e-3", "1e-3", "--out", str(tmp_path / "two")]) == 0
    printed = capsys.readouterr().out
    assert "observed order of convergence: cannot be estimated from these runs (2 step sizes; a slope needs at least three)" in printed


def test_sweep_command_writes_csv_plot_and_the_largest_rejecting_step(tmp_path, build_env, capsys):
    out = tmp_path / "sensitivity"
    assert main(["sweep", "soft", "--controller", "force", "--step-sizes", "8e-3", "4e-3", "1e-3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "observed order of convergence" in printed and "largest step that still rejects" in printed
    with open(out / "sensitivity.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [float(r["step_size"]) for r in rows] == [1e-3, 4e-3, 8e-3]
    assert {"max_body_error_mm", "rms_force_error_N", "peak_force_error_N", "touchdown_time_error_ms",
            "motor_positive_work_J", "wall_time_s", "disturbance_rejected"} <= set(rows[0])
    assert (out / "sensitivity.png").stat().st_size > 10_000


def run_grid(bundle, processes):
    with LocalExecutor(bundle, processes=processes) as executor:
        return grid_study("drop", "force", {"plant.reflected_inertia": [0.1, 1.0], "ground.drop_depth": [0.02, 0.05]},
                          None, [2e-3], executor)


def test_grid_sweep_is_tidy_and_the_same_on_one_or_two_processes(bundle):
    one, two = run_grid(bundle, 1), run_grid(bundle, 2)
    assert len(one["rows"]) == 4
    assert {(r["plant.reflected_inertia"], r["ground.drop_depth"]) for r in one["rows"]} == {
        (0.1, 0.02), (0.1, 0.05), (1.0, 0.02), (1.0, 0.05)}
    for a, b in zip(one["rows"], two["rows"]):  # repr: a NaN metric equals itself
        assert {k: repr(v) for k, v in a.items() if k != "wall_time_s"} == {k: repr(v) for k, v in b.items() if k != "wall_time_s"}
    assert all(not r["error"] for r in one["rows"])


def test_terrain_seeds(tmp_path, build_env, capsys):
    out = tmp_path / "terrain"
    assert main(["sweep", "random", "--terrain-seeds", "0..3", "--step-sizes", "2e-3", "--set", "ground.terrain_hops=3",
                 "--out", str(out)]) == 0
    with open(out / "sweep.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["terrain_seed"] for r in rows] == ["0", "1", "2", "3"]
    assert len({r["max_body_error_mm"] for r in rows}) == 4  # different terrains, different runs
    assert (out / "sweep.png").exists()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_same_sweep_on_a_dask_cluster_started_by_hand(tmp_path, build_env, capsys):
    pytest.importorskip("distributed")
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    port = free_port()
    # Dask's scratch space defaults to $TMPDIR/dask-scratch-space, left behind: keep it here. The
    # workers' own scratch folders too: terminated, they cannot remove them (the next run of
    # hopper-cosim removes folders of dead processes; this test's folder goes with pytest's).
    (tmp_path / "tmp").mkdir()
    scratch = {**os.environ, "DASK_TEMPORARY_DIRECTORY": str(tmp_path / "scratch"), "TMPDIR": str(tmp_path / "tmp")}
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 cwd=tmp_path, env=scratch, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker_dir = tmp_path / "worker"
    worker_dir.mkdir()
    environment = {k: v for k, v in scratch.items() if k != "HOPPER_COSIM_BUILD_DIR"}  # workers get the FMUs shipped
    worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                               "--no-dashboard", "--local-directory", str(worker_dir)],
                              cwd=worker_dir, env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(f"tcp://127.0.0.1:{port}", timeout="5s") as client:
                    if len(client.scheduler_info()["workers"]) >= 2:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the Dask cluster did not come up"
            time.sleep(0.5)
        arguments = ["sweep", "drop", "--grid", "plant.reflected_inertia=0.1,1.0", "--step-sizes", "2e-3"]
        assert main([*arguments, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "dask")]) == 0
        assert main([*arguments, "--processes", "1", "--out", str(tmp_path / "local")]) == 0
    finally:
        worker.terminate()
        scheduler.terminate()
        worker.wait(timeout=30)
        scheduler.wait(timeout=30)

    def numbers(folder):
        with open(folder / "sweep.csv") as stream:
            return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(stream)]

    assert numbers(tmp_path / "dask") == numbers(tmp_path / "local")


@pytest.mark.parametrize("argv, fragment", [
    (["drop", "--grid", "plant.body_mas=9,10"], "--grid plant.body_mas=9,10: plant has no variable 'body_mas' (did you mean 'body_mass'?)"),
    (["drop", "--grid", "plnt.body_mass=9,10"], "unknown instance 'plnt' (did you mean 'plant'?)"),
    (["drop", "--grid", "plant.body_mass=-1,10"], "--grid plant.body_mass=-1,10: plant refused its start values"),
    (["drop", "--grid", "ground.scenario=dorp"], "unknown scenario 'dorp' (did you mean 'drop'?)"),
    (["drop", "--terrain-seeds", "0..3"], "--terrain-seeds needs the scenario 'random'"),
    (["soft", "--step-sizes", "5", "1e-3"], "longer than a whole hop"),
    (["drop", "--set", "plant.gear_ratio=inf", "--grid", "plant.body_mass=9,10"], "plant.gear_ratio: value 'inf' is not finite"),
])
def test_a_sweep_checks_everything_before_the_first_run(tmp_path, build_env, capsys, monkeypatch, argv, fragment):
    import cosim.studies.grid as grid
    import cosim.studies.sensitivity as sensitivity

    started = []
    monkeypatch.setattr(grid, "run_cosim_task", lambda *a: started.append(a))
    monkeypatch.setattr(sensitivity, "run_cosim_task", lambda *a: started.append(a))
    out = tmp_path / "never"
    assert main(["sweep", *argv, "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert err.count("error:") == len(set(line for line in err.splitlines() if "error:" in line))  # no repeats
    assert started == [] and not out.exists()  # no run, no empty table or plot


def test_a_sweep_flags_physically_invalid_runs_in_the_table_and_the_terminal(tmp_path, build_env, capsys):
    out = tmp_path / "grid"
    assert main(["sweep", "drop", "--grid", "plant.reflected_inertia=0.03,1", "--out-dir", str(out)]) == 0
    with open(out / "sweep.csv") as stream:
        rows = {r["plant.reflected_inertia"]: r for r in csv.DictReader(stream)}
    # 0.03 kg.m2 with the default gains drives the actuator out of its travel and the body
    # through the ground (docs/physics.md's validity checks); 1 kg.m2 (the thesis's value) stays valid.
    assert rows["0.03"]["physically_valid"] == "0" and float(rows["0.03"]["body_below_ground_s"]) > 0.1
    assert rows["1"]["physically_valid"] == "1"
    assert all(float(rows["1"][f"{c}_s"]) == 0 for c in ("spring_bottomed", "actuator_out_of_travel", "body_below_ground"))
    err = capsys.readouterr().err
    assert "1 of 2 runs ended in a physically invalid state" in err and "plant.reflected_inertia=0.03" in err


def test_sweep_progress_is_a_plain_line_when_not_on_a_terminal(tmp_path, build_env, capsys):
    assert main(["sweep", "drop", "--grid", "plant.reflected_inertia=0.3,1", "--out-dir", str(tmp_path / "g")]) == 0
    err = capsys.readouterr().err
    assert "sweep: 2/2 runs" in err and "0 failed" in err and "\r" not in err


def test_no_scheduler_at_the_address_is_one_line_of_bad_input_within_seconds(tmp_path, build_env, capsys):
    import socket
    import time

    with socket.socket() as unused:  # a port nothing listens on
        unused.bind(("127.0.0.1", 0))
        port = unused.getsockname()[1]
    started = time.perf_counter()
    assert main(["sweep", "soft", "--step-sizes", "4e-3", "2e-3", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--out", str(tmp_path / "dask")]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answers there" in err and "dask scheduler --host" in err
    assert "simulation failed" not in err and time.perf_counter() - started < 15
    assert not (tmp_path / "dask" / "sensitivity.csv").exists()


def test_a_sweep_does_not_overwrite_an_earlier_one_without_force(tmp_path, build_env, capsys):
    out = tmp_path / "grid"
    argv = ["sweep", "drop", "--grid", "plant.body_mass=9,10", "--step-sizes", "2e-3", "--out", str(out)]
    assert main(argv) == 0
    first = (out / "sweep.csv").read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    assert "holds sweep.csv from an earlier sweep; give another folder, or --force to replace it" in capsys.readouterr().err
    assert (out / "sweep.csv").read_bytes() == first
    assert main([*argv, "--force"]) == 0


def test_a_grid_figure_with_runs_far_off_uses_a_log_axis():
    from cosim.studies.grid import _grid_figure

    rows = [{"plant.body_mass": m, "max_body_error_mm": e, "error": "", "physically_valid": e < 1000, "step_size": 1e-3,
             "terrain_seed": ""} for m, e in ((9.0, 2.0), (10.0, 3.0), (11.0, 2000.0))]
    figure = _grid_figure({"rows": rows, "keys": ["plant.body_mass"], "scenario": "drop", "controller": "force"}, {})
    assert figure.axes[0].get_yscale() == "log" and "log scale" in figure.axes[0].get_ylabel()
    rows[2]["max_body_error_mm"] = 4.0
    figure = _grid_figure({"rows": rows, "keys": ["plant.body_mass"], "scenario": "drop", "controller": "force"}, {})
    assert figure.axes[0].get_yscale() == "linear"


def test_the_sensitivity_figure_labels_the_steps_swept_and_no_minor_ticks(tmp_path):
    import cosim.studies.sensitivity as sensitivity

    captured = []
    real = sensitivity.save_figure if hasattr(sensitivity, "save_figure") else None
    rows = [{"step_size": h, "max_body_error_mm": 10 * h, "rms_body_error_mm": 5 * h, "disturbance_rejected": 1, "error": ""}
            for h in (1e-3, 2e-3, 4e-3)]
    study = {"rows": rows, "order_rms": 1.0, "order_max": 1.0, "order_caveat": None, "largest_rejecting_step": 4e-3,
             "scenario": "soft", "controller": "force", "coupling": "gauss-seidel"}
    if real is not None:
        sensitivity.save_figure = lambda figure, path: captured.append(figure) or real(figure, path)
    try:
        sensitivity.write_sensitivity(study, tmp_path)
    finally:
        if real is not None:
            sensitivity.save_figure = real
    axis = captured[0].axes[0]
    assert [label.get_text() for label in axis.get_xticklabels()] == ["1", "2", "4"]
    assert list(axis.xaxis.get_minorticklocs()) == []  # no minor ticks, so no crowded minor labels


def test_a_sweep_through_the_fmi3_set_writes_the_fmi2_sweeps_table(tmp_path, build_env, capsys):
    # --fmi-version 3 goes to the workers with the task and the FMI 3 set as their bundle.
    import csv

    def table(folder):
        rows = list(csv.DictReader((folder / "sweep.csv").open()))
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]

    arguments = ["sweep", "drop", "--grid", "plant.reflected_inertia=0.3,1", "--processes", "1"]
    assert main([*arguments, "--out-dir", str(tmp_path / "two")]) == 0
    assert main([*arguments, "--fmi-version", "3", "--out-dir", str(tmp_path / "three")]) == 0
    assert table(tmp_path / "three") == table(tmp_path / "two") and len(table(tmp_path / "two")) == 2


@pytest.mark.parametrize("value, command", [("0", "sweep"), ("two", "robustness"), ("-1", "reproduce")])
def test_a_bad_default_number_of_processes_in_the_environment_is_bad_input(tmp_path, build_env, capsys, monkeypatch, value,
                                                                           command):
    monkeypatch.setenv("HOPPER_COSIM_PROCESSES", value)
    arguments = {"sweep": ["drop", "--step-sizes", "1e-3", "2e-3"], "robustness": ["--samples", "2"], "reproduce": []}[command]
    assert main([command, *arguments, "--out-dir", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert err == (f"hopper-cosim: error: HOPPER_COSIM_PROCESSES={value!r}: must be an integer >= 1 (the worker processes a "
                   f"study uses when --processes is not given)\n")
    assert not (tmp_path / "never").exists()


def test_the_environment_sets_the_default_number_of_processes_and_the_option_wins(monkeypatch):
    from cosim.studies.executors import LocalExecutor, default_processes

    monkeypatch.delenv("HOPPER_COSIM_PROCESSES", raising=False)
    assert default_processes() == min(2, os.cpu_count() or 1)
    monkeypatch.setenv("HOPPER_COSIM_PROCESSES", " 3 ")
    assert default_processes() == 3
    monkeypatch.setenv("HOPPER_COSIM_PROCESSES", "1")
    with LocalExecutor() as here:
        assert here.processes == 1 and here.worker_pids == []
        assert here.map(lambda task, folder: (task, os.getpid(), folder), [1, 2]) == [(1, os.getpid(), None), (2, os.getpid(), None)]
    with LocalExecutor(processes=2) as pool:
        assert pool.processes == 2 and len(pool.worker_pids) == 2
