"""Our Python FMUs in a native host that instantiates two of them at the same moment in two
threads and then steps both in parallel (tests/support/parallel_host.c), in a bare environment.

Each FMU has a copy of our loader of its own. Before the loader took a lock that every copy in
the process shares (fmus/c/python_loader.c, process_lock), both copies started the interpreter
at once: for HopperPlant with ForceController, 15 of 20 runs ended in SIGSEGV, 2 in "Fatal Python
error", 2 in an abort and 1 hung."""

from __future__ import annotations

import itertools
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from support.native import PYTHON_FMI3_FMUS, PYTHON_FMUS, bare_environment, build_parallel_host, parallel_arguments

RUNS = 20
# Every pair of two different Python FMUs of ours, FMI 2 and 3 mixed: 66 pairs.
EVERY_PAIR = list(itertools.combinations(PYTHON_FMUS + PYTHON_FMI3_FMUS, 2))


@pytest.fixture(scope="module")
def parallel_host(tmp_path_factory) -> Path:
    return build_parallel_host(tmp_path_factory.mktemp("parallel-host"))


def test_every_pair_of_our_python_fmus_instantiated_at_once_in_two_threads_runs_20_times(parallel_host, built_fmus, tmp_path):
    # 1320 processes, two at a time (some 85 s on the project's 2 cores): each instantiates a
    # pair at the same moment in two threads, then steps both in parallel, 20 steps.
    commands = []
    for first, second in EVERY_PAIR:
        place = tmp_path / f"{first}-{second}"
        commands += [[str(parallel_host), *parallel_arguments(built_fmus[first], place / "a"),
                      *parallel_arguments(built_fmus[second], place / "b"), "20"]] * RUNS

    def run(command):
        try:
            done = subprocess.run(command, capture_output=True, text=True, env=bare_environment(tmp_path), timeout=60)
            return None if done.returncode == 0 else (command[2], command[7], done.returncode, done.stderr[-300:])
        except subprocess.TimeoutExpired:
            return (command[2], command[7], "hung", "")

    with ThreadPoolExecutor(max_workers=2) as pool:
        failed = [outcome for outcome in pool.map(run, commands) if outcome is not None]
    assert not failed, f"{len(failed)} of {len(commands)} runs failed: {failed[:3]}"
