"""What a self-contained Python FMU costs (``hopper-cosim build --self-contained``): its size, and
the time from loading its binary to the end of its first step in a plain C host, beside the
plain FMU's, measured side by side in one run (best of 5, alternated).

The host is the tests' ``fmi2_host.c`` / ``fmi3_host.c`` (no Python in the process), each FMU
unpacked once, run in a bare environment: the process's whole life, which is what a native host
pays once per process (the loader starts the CPython, which imports the FMU's code).

    python benchmarks/bench_self_contained.py
"""

from __future__ import annotations

import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from _common import machine

from fmus.packaging import FMUS, build_fmu
from toolchain.compiler import compile_c

NAMES = ("HopperPlant", "Ground", "ForceController", "HopperPlant3", "Ground3")
HOSTS = Path(__file__).resolve().parents[1] / "tests" / "support"


def _host(folder: Path, version: int) -> Path:
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    return compile_c([HOSTS / f"fmi{version}_host.c"], folder / f"fmi{version}_host", ["-O1", "-std=c99", f"-I{headers}"], ["-ldl"])


def _command(host: Path, fmu: Path, folder: Path) -> list[str]:
    """One step of 1 ms of ``fmu`` (unpacked into ``folder``) in ``host``, printing nothing."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    model = description.coSimulation.modelIdentifier
    if description.fmiVersion == "3.0":
        binary, resources = folder / "binaries" / "x86_64-linux" / f"{model}.so", f"{folder / 'resources'}/"
    else:
        binary, resources = folder / "binaries" / "linux64" / f"{model}.so", (folder / "resources").as_uri()
    return [str(host), str(binary), resources, description.guid, "bench", "0.001", "0.001", "-", "-", "-"]


def _seconds(command: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env={"PATH": "/usr/bin:/bin", "HOME": "/tmp"})
    return time.perf_counter() - started


def main() -> None:
    print(machine())
    specs = {spec.model_name: spec for spec in FMUS}
    with tempfile.TemporaryDirectory(prefix="hopper-bench-") as scratch:
        work = Path(scratch)
        hosts = {2: _host(work, 2), 3: _host(work, 3)}
        print(f"{'FMU':<16} {'plain MB':>9} {'self-contained MB':>18} {'unpacked MB':>12} {'files':>6} "
              f"{'plain s':>8} {'self-contained s':>17} {'ratio':>6}")
        for name in NAMES:
            spec = specs[name]
            plain = build_fmu(spec, work / "plain")
            carried = build_fmu(spec, work / "self-contained", self_contained=True)
            with zipfile.ZipFile(carried) as archive:
                unpacked = sum(item.file_size for item in archive.infolist()) / 1e6
                files = len(archive.infolist())
            host = hosts[spec.fmi_version]
            commands = {"plain": _command(host, plain, work / "run" / f"{name}-plain"),
                        "self-contained": _command(host, carried, work / "run" / f"{name}-carried")}
            times = {kind: [] for kind in commands}
            for _ in range(5):
                for kind, command in commands.items():
                    times[kind].append(_seconds(command))
            best = {kind: min(values) for kind, values in times.items()}
            print(f"{name:<16} {plain.stat().st_size / 1e6:>9.1f} {carried.stat().st_size / 1e6:>18.1f} {unpacked:>12.1f} "
                  f"{files:>6} {best['plain']:>8.3f} {best['self-contained']:>17.3f} "
                  f"{best['self-contained'] / best['plain']:>6.2f}")


if __name__ == "__main__":
    main()
