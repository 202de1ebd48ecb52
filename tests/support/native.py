"""Running FMUs in native processes for the tests: a bare environment, the plain C hosts of
``fmi2_host.c`` and ``fmi3_host.c``, the FMU Compliance Checker's build, archive helpers."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import pytest

from toolchain.compiler import c_compiler, compile_c

HERE = Path(__file__).resolve().parent
# Our FMUs built from Python: each gets our loader as its binary.
PYTHON_FMUS = ("HopperPlant", "Ground", "ForceController", "PredictiveController", "Sensors", "AdaptiveController")
# The same as FMI 3.0 FMUs (pythonfmu3).
PYTHON_FMI3_FMUS = tuple(f"{name}3" for name in PYTHON_FMUS)


# The FMU Compliance Checker's offline build, beside the clone when the workplace has it.
FMUCHECK_SCRIPT = Path(__file__).resolve().parents[3] / "shared" / "tools" / "fmucheck" / "build.sh"


class FmuCheckBuild:
    """The FMU Compliance Checker built from its sources once per session, in the background.

    Its build takes some 25 s of two cores; started when the session is collected (by
    ``tests/conftest.py``, if a collected test needs it) at a low priority, it runs while the
    tests that need one core run, and the tests that use the checker wait for it.
    """

    def __init__(self) -> None:
        self.process: subprocess.Popen | None = None
        self.folder: Path | None = None

    def start(self) -> None:
        if self.process is not None or not FMUCHECK_SCRIPT.exists():
            return
        self.folder = Path(tempfile.mkdtemp(prefix="hopper-fmucheck-"))
        # The system's tools first: fmpy's dependency on pip's cmake 4 puts one first on a
        # virtualenv's PATH, and cmake 4 does not build the checker's old CMake project.
        path = os.pathsep.join(["/usr/bin", "/bin", os.environ.get("PATH", "")])
        self.process = subprocess.Popen(["nice", "-n", "10", "bash", str(FMUCHECK_SCRIPT), str(self.folder / "build")],
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                        env={**os.environ, "PATH": path})

    def result(self) -> Path:
        """The checker's program, once built (the calling test fails with the build's output if it did not build)."""
        self.start()
        output, _ = self.process.communicate(timeout=900)
        assert self.process.returncode == 0, (output or "")[-3000:]
        return self.folder / "build" / "install" / "fmuCheck.linux64"

    def remove(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


FMUCHECK_BUILD = FmuCheckBuild()


def bare_environment(home: Path) -> dict[str, str]:
    """What ``env -i PATH=/usr/bin:/bin HOME=...`` leaves: no LD_PRELOAD, PYTHONPATH,
    PYTHONHOME or virtualenv."""
    return {"PATH": "/usr/bin:/bin", "HOME": str(home)}


def build_host(folder: Path, fmi_version: int = 2) -> Path:
    """``fmi2_host.c`` (or ``fmi3_host.c``) compiled into ``folder`` (the test skips without a C compiler)."""
    import fmpy

    if c_compiler() is None:
        pytest.skip("no C compiler to build the plain C host")
    headers = Path(fmpy.__file__).parent / "c-code"
    name = f"fmi{fmi_version}_host"
    return compile_c([HERE / f"{name}.c"], folder / name, ["-O1", "-std=c99", "-Wall", f"-I{headers}"], ["-ldl"])


def build_parallel_host(folder: Path) -> Path:
    """``parallel_host.c`` compiled into ``folder``: two FMUs instantiated at once in two threads,
    then stepped in parallel (the test skips without a C compiler)."""
    import fmpy

    if c_compiler() is None:
        pytest.skip("no C compiler to build the parallel host")
    headers = Path(fmpy.__file__).parent / "c-code"
    return compile_c([HERE / "parallel_host.c"], folder / "parallel_host",
                     ["-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", f"-I{headers}"], ["-ldl", "-lpthread"])


def parallel_arguments(fmu: Path, folder: Path) -> list[str]:
    """The parallel host's VERSION BINARY RESOURCES TOKEN NAME of one FMU, unpacked into ``folder``."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    model = description.coSimulation.modelIdentifier
    if description.fmiVersion == "3.0":
        return ["3", str(folder / "binaries" / "x86_64-linux" / f"{model}.so"), f"{folder / 'resources'}/", description.guid, model]
    return ["2", str(folder / "binaries" / "linux64" / f"{model}.so"), (folder / "resources").as_uri(), description.guid, model]


def unpack(fmu: Path, folder: Path) -> Path:
    """``fmu`` extracted into ``folder``."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def with_record(fmu: Path, target: Path, **changes: str) -> Path:
    """A copy of a Python FMU whose ``resources/python-host.txt`` has ``changes`` (as an FMU
    built on another machine would)."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "resources/python-host.txt":
                values = dict(line.split("=", 1) for line in data.decode().splitlines())
                values.update(changes)
                data = "".join(f"{key}={value}\n" for key, value in values.items()).encode()
            copy.writestr(item, data)
    return target


def outputs(description) -> tuple[list, list, list]:
    """The Real (FMI 3: Float64), Integer (Int32) and Boolean outputs of a model description (fmpy's variables)."""
    chosen = [v for v in description.modelVariables if v.causality == "output"]
    return ([v for v in chosen if v.type in ("Real", "Float64")], [v for v in chosen if v.type in ("Integer", "Enumeration", "Int32")],
            [v for v in chosen if v.type == "Boolean"])


def run_in_host(host: Path, fmu: Path, folder: Path, step: float = 1e-3, stop: float = 1.0,
                environment: dict | None = None, instance: str = "native", starts: tuple[str, ...] = (),
                wrapper: tuple[str, ...] = ()) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``fmu`` in the plain C host of its FMI version (``host``, built by :func:`build_host`
    for it) in a bare environment; the process and the names of the printed columns after ``time``.

    ``starts`` are the host's start-value arguments (``VR=VALUE`` for a Real, ``iVR=VALUE`` for an
    Integer); ``wrapper`` is a command the host runs under (``unshare ...``, ``strace ...``)."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    unpacked = unpack(fmu, folder / "fmu")
    model = description.coSimulation.modelIdentifier
    reals, integers, booleans = outputs(description)
    refs = [",".join(str(v.valueReference) for v in group) or "-" for group in (reals, integers, booleans)]
    if description.fmiVersion == "3.0":  # a resource path (with its separator), the instantiation token
        binary, resources, token = unpacked / "binaries" / "x86_64-linux" / f"{model}.so", f"{unpacked / 'resources'}/", description.guid
    else:
        binary, resources, token = unpacked / "binaries" / "linux64" / f"{model}.so", (unpacked / "resources").as_uri(), description.guid
    command = [*wrapper, str(host), str(binary), resources, token, instance, repr(step), repr(stop), *refs, *starts]
    done = subprocess.run(command, capture_output=True, text=True, env=environment or bare_environment(folder), timeout=300)
    return done, [v.name for v in (*reals, *integers, *booleans)]
