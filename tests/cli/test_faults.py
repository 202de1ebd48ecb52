"""Faults lose nothing: a sweep whose worker dies completes every other run and retries the lost
one; a killed sweep leaves no worker behind and resumes to the table an uninterrupted sweep
writes; Ctrl-C ends sweep and reproduce in one line with exit code 130 and nothing left in the
temporary folder."""

from __future__ import annotations

import csv
import ctypes
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from support.commands import console

from cosim.studies.executors import LocalExecutor
from cosim.studies.workers import WorkerLost, WorkerPool

SEEDS = "0..119"  # 120 random-terrain runs: about 3 s on 2 workers, long enough to hit mid-way
# Two workers, whatever HOPPER_COSIM_PROCESSES says: these tests kill and watch worker processes.
SWEEP = ["sweep", "random", "--terrain-seeds", SEEDS, "--processes", "2"]


# -- the pool itself, on tasks that die on purpose ---------------------------------------------------
def die_on(task):
    """``("ok", x)`` returns x; ``("segfault", _)`` reads address 0; ``("kill", _)`` SIGKILLs
    itself; ``("once", marker)`` SIGKILLs itself the first time only (``marker`` a file)."""
    kind, value = task
    if kind == "segfault":
        import faulthandler

        faulthandler.disable()  # pytest enabled it: its dump would only be noise here
        ctypes.string_at(0)
    if kind == "kill" or (kind == "once" and not Path(value).exists()):
        if kind == "once":
            Path(value).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return value


def test_a_task_whose_worker_dies_is_retried_on_a_fresh_worker_and_then_lost_alone(tmp_path):
    pool = WorkerPool(2, retries=1)
    try:
        tasks = [("ok", 1), ("segfault", None), ("once", str(tmp_path / "marker")), ("kill", None), ("ok", 5)]
        futures = [pool.submit(die_on, task) for task in tasks]
        assert futures[0].result(timeout=60) == 1 and futures[4].result(timeout=60) == 5
        assert futures[2].result(timeout=60) == str(tmp_path / "marker")  # died once, done on the retry
        for future, reason in ((futures[1], "worker died: SIGSEGV"), (futures[3], "worker died: SIGKILL")):
            error = future.exception(timeout=60)
            assert isinstance(error, WorkerLost) and error.reason == reason and error.attempts == 2
        assert len(pool.pids) == 2  # every dead worker replaced
        assert sorted(pool.deaths).count("worker died: SIGKILL") == 3  # "once" once, "kill" twice
    finally:
        pool.close()


def test_an_executor_records_a_lost_task_with_its_reason_and_without_retries_fails_it_at_once(tmp_path):
    with LocalExecutor(None, processes=2, retries=0) as executor:
        executor.lost = lambda task, reason: f"lost: {reason}"
        results = executor.map(lambda_free_call, [("ok", 1), ("once", str(tmp_path / "m")), ("ok", 3)])
    assert results == [1, "lost: worker died: SIGKILL", 3]


def lambda_free_call(task, folder):
    return die_on(task)


def test_a_dask_worker_killed_mid_map_has_its_tasks_rescheduled(tmp_path):
    distributed = pytest.importorskip("distributed")
    import dask

    from cosim.studies.executors import DaskExecutor

    # Dask's scratch space here, not left in $TMPDIR as dask-scratch-space.
    with dask.config.set({"temporary-directory": str(tmp_path)}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        executor = DaskExecutor(None, cluster.scheduler_address)
        try:
            victims = list(executor.client.run(os.getpid).values())
            killed = []

            def kill_one(done, total, result):
                if done == 3 and not killed:
                    os.kill(victims[0], signal.SIGKILL)
                    killed.append(victims[0])

            executor.progress = kill_one
            results = executor.map(slow_square, list(range(16)))
        finally:
            executor.close()
    assert killed and results == [i * i for i in range(16)]


def slow_square(task, folder):
    time.sleep(0.3)
    return task * task


# -- the command line -----------------------------------------------------------------------------
@pytest.fixture
def sweep_env(tmp_path, built_fmus):
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    return temporary, {**os.environ, "TMPDIR": str(temporary), "HOPPER_COSIM_BUILD_DIR": str(next(iter(built_fmus.values())).parent)}


@pytest.fixture(scope="module")
def undisturbed_table(tmp_path_factory, built_fmus):
    folder = tmp_path_factory.mktemp("undisturbed")
    env = {**os.environ, "HOPPER_COSIM_BUILD_DIR": str(next(iter(built_fmus.values())).parent)}
    done = subprocess.run([console(), *SWEEP, "--out-dir", str(folder)], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return table(folder)


def table(folder: Path) -> list[dict]:
    with open(folder / "sweep.csv") as stream:
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(stream)]


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    found.append(int(entry.name))
            except (OSError, IndexError):
                pass
    return found


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def start(arguments: list[str], cwd: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen([console(), *arguments], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def wait_for_journal(folder: Path, runs: int, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + 120
    while len(list((folder / "journal").glob("run-*.pickle"))) < runs:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)


@pytest.mark.parametrize("retries", [1, 0])
def test_a_worker_killed_mid_sweep_loses_only_its_run_and_only_without_retries(tmp_path, sweep_env, undisturbed_table, retries):
    temporary, env = sweep_env
    sweep = start([*SWEEP, "--retries", str(retries), "--out-dir", "out"], tmp_path, env)
    wait_for_journal(tmp_path / "out", 20, sweep)
    workers = children(sweep.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    out, err = sweep.communicate(timeout=300)
    rows = table(tmp_path / "out")
    assert len(rows) == len(undisturbed_table)
    failed = [i for i, row in enumerate(rows) if row["error"]]
    if retries:
        assert sweep.returncode == 0, err
        assert rows == undisturbed_table
    else:
        assert sweep.returncode == 1, err
        assert len(failed) == 1 and rows[failed[0]]["error"] == "worker died: SIGKILL"
        assert rows[failed[0]]["physically_valid"] == ""
        assert [r for i, r in enumerate(rows) if i != failed[0]] == [r for i, r in enumerate(undisturbed_table) if i != failed[0]]
        assert "1 of 120 runs failed" in err and "exit code 1" in err
    assert not (tmp_path / "out" / "journal").exists()
    assert list(temporary.iterdir()) == []


def test_a_sweep_killed_with_sigkill_leaves_no_worker_and_resumes_to_the_same_table(tmp_path, sweep_env, undisturbed_table):
    temporary, env = sweep_env
    sweep = start([*SWEEP, "--out-dir", "out"], tmp_path, env)
    wait_for_journal(tmp_path / "out", 30, sweep)
    workers = children(sweep.pid)
    assert len(workers) == 2
    sweep.kill()
    sweep.wait(timeout=60)  # not communicate: a worker left alive would hold its pipes open
    deadline = time.monotonic() + 5
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(w) for w in workers), "a worker outlived its killed sweep by 5 s"
    # Their scratch folders went with them (the parent's own wait for the next run to sweep them).
    assert not [p.name for p in temporary.iterdir() if any(f"-{w}-" in p.name for w in workers)]
    finished = len(list((tmp_path / "out" / "journal").glob("run-*.pickle")))
    assert 30 <= finished < 120

    def again(*options):
        return subprocess.run([console(), *SWEEP[:3], *options, "--out-dir", "out"], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)

    plain = again(SEEDS)
    assert plain.returncode == 2 and "holds the journal of an interrupted sweep" in plain.stderr and "--resume" in plain.stderr
    other = again("0..118", "--resume")
    assert other.returncode == 2
    assert "terrain_seeds: journal \"0..119\", now \"0..118\"" in other.stderr
    resumed = again(SEEDS, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming: {finished} finished runs" in resumed.stdout
    assert table(tmp_path / "out") == undisturbed_table
    assert not (tmp_path / "out" / "journal").exists()
    assert list(temporary.iterdir()) == []


# In process (--processes 1) a Ctrl-C lands inside an FMU's Python code, which returns it as a
# failed step: the sweep must still stop, not record a failed run and go on.
@pytest.mark.parametrize("command, wait", [(["sweep", "random", "--terrain-seeds", "0..399", "--out-dir", "out"], 2.0),
                                           (["sweep", "random", "--terrain-seeds", "0..399", "--processes", "1", "--out-dir", "out"], 2.0),
                                           (["reproduce", "--out-dir", "out"], 5.0)])
def test_ctrl_c_ends_in_one_line_with_exit_code_130_and_an_empty_temporary_folder(tmp_path, sweep_env, command, wait):
    temporary, env = sweep_env
    process = start(command, tmp_path, env)
    time.sleep(wait)
    assert process.poll() is None
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    lines = [line for line in err.splitlines() if not line.startswith(("sweep:", "reference sweeps:", "reference runs:",
                                                                       "co-simulation runs:"))]
    assert lines[0] == "hopper-cosim: interrupted", err
    assert list(temporary.iterdir()) == []
    if command[0] == "reproduce":  # its files are written at the end: the folder it made is gone
        assert lines == ["hopper-cosim: interrupted"] and not (tmp_path / "out").exists(), err
    if command[0] == "sweep":  # the journal holds every run that finished, each whole, and the line after says how to finish
        import pickle

        finished = len(list((tmp_path / "out" / "journal").glob("run-*.pickle")))
        assert lines[1:] == [f"hopper-cosim: {finished} finished runs are kept in out/journal; finish the sweep with: hopper-cosim "
                             f"{' '.join(command)} --resume"], err

        for entry in (tmp_path / "out" / "journal").glob("run-*.pickle"):
            pickle.loads(entry.read_bytes())
        assert not list((tmp_path / "out" / "journal").glob(".*"))


def test_a_ctrl_c_that_lands_in_a_weakref_callback_still_stops_the_command(monkeypatch, capsys):
    # Python drops an exception raised inside a weakref callback or a destructor; a Ctrl-C
    # that arrives there (a WeakKeyDictionary's clean-up, as once in reproduce) must still
    # end the command with exit 130 rather than let it run to its end with exit 0.
    import weakref

    from cosim.cli import main, run_commands

    finished = []

    def command(args):
        class Held:
            pass

        held = Held()
        reference = weakref.ref(held, lambda _: signal.raise_signal(signal.SIGINT) or sum(range(1000)))
        del held  # the callback runs here, and the Ctrl-C inside it
        assert reference() is None
        for _ in range(200):
            time.sleep(0.01)
        finished.append(True)
        return 0

    monkeypatch.setattr(run_commands, "scenarios_command", command)
    assert main(["scenarios"]) == 130
    assert not finished and capsys.readouterr().err.endswith("hopper-cosim: interrupted\n")
