"""Running FMUs in native processes for the tests: a bare environment, the plain C host of
``fmi2_host.c``, archive helpers."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import pytest

from toolchain.compiler import c_compiler, compile_c

HERE = Path(__file__).resolve().parent
# Our FMUs built from Python: each gets our loader as its binary.
PYTHON_FMUS = ("HopperPlant", "Ground", "ForceController", "PredictiveController", "Sensors", "AdaptiveController")


def bare_environment(home: Path) -> dict[str, str]:
    """What ``env -i PATH=/usr/bin:/bin HOME=...`` leaves: no LD_PRELOAD, PYTHONPATH,
    PYTHONHOME or virtualenv."""
    return {"PATH": "/usr/bin:/bin", "HOME": str(home)}


def build_host(folder: Path) -> Path:
    """``fmi2_host.c`` compiled into ``folder`` (the test skips without a C compiler)."""
    import fmpy

    if c_compiler() is None:
        pytest.skip("no C compiler to build the plain C host")
    headers = Path(fmpy.__file__).parent / "c-code"
    return compile_c([HERE / "fmi2_host.c"], folder / "fmi2_host", ["-O1", "-std=c99", f"-I{headers}"], ["-ldl"])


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
    """The Real, Integer and Boolean outputs of a model description (fmpy's variables)."""
    chosen = [v for v in description.modelVariables if v.causality == "output"]
    return ([v for v in chosen if v.type == "Real"], [v for v in chosen if v.type in ("Integer", "Enumeration")],
            [v for v in chosen if v.type == "Boolean"])


def run_in_host(host: Path, fmu: Path, folder: Path, step: float = 1e-3, stop: float = 1.0,
                environment: dict | None = None, instance: str = "native") -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``fmu`` in the plain C host in a bare environment; the process and the names of the
    printed columns after ``time``."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    unpacked = unpack(fmu, folder / "fmu")
    model = description.coSimulation.modelIdentifier
    reals, integers, booleans = outputs(description)
    refs = [",".join(str(v.valueReference) for v in group) or "-" for group in (reals, integers, booleans)]
    command = [str(host), str(unpacked / "binaries" / "linux64" / f"{model}.so"), (unpacked / "resources").as_uri(),
               description.guid, instance, repr(step), repr(stop), *refs]
    done = subprocess.run(command, capture_output=True, text=True, env=environment or bare_environment(folder), timeout=300)
    return done, [v.name for v in (*reals, *integers, *booleans)]
