"""Runs leave nothing in the temporary folder: sweeps (with worker processes), runs and failing
runs, each in its own process with TMPDIR pointed at an empty folder; and the folders of a
process killed with SIGKILL are removed by the next process."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.commands import console


@pytest.fixture
def scratch_env(tmp_path, built_fmus):
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    env = {**os.environ, "TMPDIR": str(temporary), "HOPPER_COSIM_BUILD_DIR": str(next(iter(built_fmus.values())).parent)}
    return temporary, env


def run(arguments: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([console(), *arguments], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_sweep_run_and_failing_run_leave_the_temporary_folder_empty(tmp_path, scratch_env, misbehaving_fmu):
    temporary, env = scratch_env
    system = tmp_path / "failing.toml"
    system.write_text(f'[experiment]\nstep = 0.1\nstop = 1.0\n\n[[components]]\nname = "bad"\nfmu = "{misbehaving_fmu}"\n'
                      'start = { behaviour = 2, fail_time = 0.5 }\n')
    commands = [
        (["sweep", "soft", "--step-sizes", "4e-3", "2e-3", "--processes", "2", "--out", "sens"], 0),
        # The grid sweep opens the FMUs in the main process (its up-front checks) before its
        # workers fork: each must still remove its own folders.
        (["sweep", "drop", "--grid", "plant.body_mass=9,10", "--out", "grid"], 0),
        (["run", "drop", "--output", "drop.csv"], 0),
        (["run", "--system", str(system), "--output", "bad.csv"], 1),
    ]
    for arguments, code in commands:
        done = run(arguments, tmp_path, env)
        assert done.returncode == code, done.stderr
        # Checked after each command: the next one would sweep a dead process's folders away.
        assert sorted(p.name for p in temporary.iterdir()) == [], arguments


def test_folders_of_a_killed_process_are_removed_by_the_next_one(tmp_path, scratch_env):
    temporary, env = scratch_env
    # A process that makes scratch folders as a run does, then dies without any cleanup.
    code = ("import os, signal; from cosim.scratch import scratch_folder; "
            "scratch_folder('fmu'); scratch_folder('worker'); os.kill(os.getpid(), signal.SIGKILL)")
    killed = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert killed.returncode == -9
    left = sorted(p.name for p in temporary.iterdir())
    assert len(left) == 2 and all(name.startswith("hopper-cosim-") for name in left)
    single = run(["run", "drop", "--output", "drop.csv"], tmp_path, env)
    assert single.returncode == 0, single.stderr
    assert sorted(p.name for p in temporary.iterdir()) == []
