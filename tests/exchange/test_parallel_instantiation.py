"""Our Python FMUs in a native host that instantiates two of them at the same moment in two
threads and then steps both in parallel (tests/support/parallel_host.c), in a bare environment.

Each FMU has a copy of our loader of its own. Before the loader took a lock that every copy in
the process shares (fmus/c/python_loader.c, process_lock), both copies started the interpreter
at once: for HopperPlant with ForceController, 15 of 20 runs ended in SIGSEGV, 2 in "Fatal Python
error", 2 in an abort and 1 hung."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from support.native import HERE, bare_environment

from toolchain.compiler import c_compiler, compile_c

RUNS = 20
# FMI 2 with FMI 2, FMI 3 with FMI 3, and a mix: each pair's first instantiations at once.
PAIRS = [("HopperPlant", "ForceController"), ("Ground", "Sensors"), ("HopperPlant3", "ForceController3"),
         ("Ground3", "HopperPlant")]


@pytest.fixture(scope="module")
def parallel_host(tmp_path_factory) -> Path:
    import fmpy

    if c_compiler() is None:
        pytest.skip("no C compiler to build the parallel host")
    folder = tmp_path_factory.mktemp("parallel-host")
    headers = Path(fmpy.__file__).parent / "c-code"
    return compile_c([HERE / "parallel_host.c"], folder / "parallel_host",
                     ["-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", f"-I{headers}"], ["-ldl", "-lpthread"])


def _arguments(fmu: Path, folder: Path) -> list[str]:
    """VERSION BINARY RESOURCES TOKEN NAME of one FMU, unpacked into ``folder``."""
    description = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    model = description.coSimulation.modelIdentifier
    if description.fmiVersion == "3.0":
        return ["3", str(folder / "binaries" / "x86_64-linux" / f"{model}.so"), f"{folder / 'resources'}/", description.guid, model]
    return ["2", str(folder / "binaries" / "linux64" / f"{model}.so"), (folder / "resources").as_uri(), description.guid, model]


@pytest.mark.parametrize("first, second", PAIRS, ids=["-".join(pair) for pair in PAIRS])
def test_two_fmus_instantiated_at_once_in_two_threads_start_one_interpreter(parallel_host, built_fmus, tmp_path, first, second):
    command = [str(parallel_host), *_arguments(built_fmus[first], tmp_path / "a"), *_arguments(built_fmus[second], tmp_path / "b"),
               "50"]
    outcomes = []
    for _ in range(RUNS):
        try:
            done = subprocess.run(command, capture_output=True, text=True, env=bare_environment(tmp_path), timeout=60)
            outcomes.append((done.returncode, done.stderr[-300:]))
        except subprocess.TimeoutExpired:
            outcomes.append(("hung", ""))
    failed = [outcome for outcome in outcomes if outcome[0] != 0]
    assert not failed, f"{len(failed)} of {RUNS} runs failed: {failed[:3]}"
