"""The same exported SSP (soft ground, force control, 1 ms, 10 s) in our master, ecos (ecospy)
and libcosim (libcosimpy), in one run; best of 3 each, with the ratios.

Ours: the master alone in both couplings, and what ``hopper-cosim run --system SSP --output
x.csv`` does (load, run, write the CSV), in process and as the command itself in a fresh
process (interpreter start and imports included). ecos and libcosim step the SSP with no output
at all (what they do fastest), in process and, for ecos, in a fresh process too; the ecos
command line (the native C++ program in the ecospy wheel) runs the SSP in a bare environment,
its FMUs stepped in parallel threads and in one thread, with its CSV and without. ecospy needs
Intel TBB, which the test extra's tbb wheel brings.

    python benchmarks/bench_engines.py
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import best_of, load_tbb, machine

from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
from cosim.system.ssp import PARAMETER_SET, export_ssp, load_ssp

STEP, STOP = 1e-3, 10.0
STEPS = int(round(STOP / STEP))


def ours(ssp: Path, coupling: str, csv: Path | None = None) -> None:
    result = Master(load_ssp(ssp).with_experiment(coupling=coupling, stop=STOP)).run()
    if csv is not None:
        result.save(csv)


def ecos(ssp: Path) -> None:
    load_tbb()
    import ecospy

    simulation = ecospy.EcosSimulation(step_size=STEP, ssp_path=str(ssp))
    try:
        simulation.init(parameter_set=PARAMETER_SET)
        simulation.step(STEPS)
    finally:
        simulation.terminate()
        simulation.free()


def libcosim(ssp: Path) -> None:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(STEP * 1e9)))  # integer ns
    execution.simulate_until(int(round(STOP * 1e9)))


def in_a_fresh_process(command: list[str], folder: Path, environment: dict | None = None) -> float:
    """Wall time [s] of one command, interpreter start included."""
    started = time.perf_counter()
    subprocess.run(command, cwd=folder, check=True, capture_output=True, env=environment)
    return time.perf_counter() - started


def ecos_cli(folder: Path) -> Path | None:
    """The ecos command line from the ecospy wheel, with its execute bits (the wheel drops them)
    and the tbb wheel's library beside it (run it with LD_LIBRARY_PATH set to ``folder``)."""
    tbb = load_tbb()
    try:
        import ecospy
    except (ImportError, OSError):
        return None
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        shutil.copy2(Path(ecospy.__file__).parent / "binaries" / name, folder / name)
        os.chmod(folder / name, 0o755)
    if tbb is not None:
        shutil.copy2(tbb, folder / tbb.name)
    return folder / "ecos"


_ECOS_SCRIPT = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from bench_engines import ecos
from pathlib import Path
ecos(Path(sys.argv[1]))
"""


def main() -> None:
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as folder:
        os.environ.setdefault("TMPDIR", folder)  # ecos unpacks SSPs into $TMPDIR and leaves them
        folder = Path(folder)
        ssp = export_ssp(prepare_system("soft", "force", step_size=STEP), folder / "soft.ssp")
        ours(ssp, "gauss-seidel")  # warm up: build, extract, compile
        times = {
            "ours, Gauss-Seidel (master only)": best_of(lambda: ours(ssp, "gauss-seidel"), 3),
            "ours, Jacobi (master only)": best_of(lambda: ours(ssp, "jacobi"), 3),
            "ours, Jacobi, with the CSV (as `run --output x.csv`)": best_of(lambda: ours(ssp, "jacobi", folder / "x.csv"), 3),
            "ours, Jacobi, with .npz": best_of(lambda: ours(ssp, "jacobi", folder / "x.npz"), 3),
        }
        command = [shutil.which("hopper-cosim") or "hopper-cosim", "run", "--system", str(ssp), "--stop-time", str(STOP),
                   "--coupling", "jacobi", "--output", str(folder / "cli.csv")]
        in_a_fresh_process(command, folder)
        times["ours, `hopper-cosim run --system SSP --output x.csv` (a fresh process)"] = min(
            in_a_fresh_process(command, folder) for _ in range(3))
        for name, engine in (("ecos (ecospy), no output", ecos), ("libcosim (libcosimpy), no output", libcosim)):
            try:
                engine(ssp)
                times[name] = best_of(lambda engine=engine: engine(ssp), 3)
            except (ImportError, OSError) as error:
                print(f"{name}: not available ({error})")
        cli = ecos_cli(folder)
        if cli is not None:
            bare = {"PATH": "/usr/bin:/bin", "HOME": str(folder), "TMPDIR": str(folder), "LD_LIBRARY_PATH": str(folder)}
            base = [str(cli), "simulate", "--path", str(ssp), "--stepSize", repr(STEP), "--stopTime", repr(STOP),
                    "--parameterSet", PARAMETER_SET]
            for label, options in (("threads", []), ("one thread", ["--noParallel"])):
                for output, more in (("its CSV", []), ("no output", ["--noCsv"])):
                    command = base + options + more
                    in_a_fresh_process(command, folder, bare)
                    times[f"ecos command line, bare environment, {label}, {output}"] = min(
                        in_a_fresh_process(command, folder, bare) for _ in range(3))
        if "ecos (ecospy), no output" in times:
            ecos_command = [sys.executable, "-c", _ECOS_SCRIPT, str(ssp)]
            times["ecos (ecospy), no output (a fresh process)"] = min(in_a_fresh_process(ecos_command, folder) for _ in range(3))
    slowest = max(times.values())
    print(f"{STOP:g} s simulated, h = {STEP * 1e3:g} ms, best of 3:")
    for name, seconds in times.items():
        print(f"  {name:<72} {seconds:7.3f} s  {STOP / seconds:6.1f}x real time  {slowest / seconds:5.2f}x the slowest")
    cli, ecos_process = (times.get("ours, `hopper-cosim run --system SSP --output x.csv` (a fresh process)"),
                         times.get("ecos (ecospy), no output (a fresh process)"))
    if cli and ecos_process:
        print(f"the command with its CSV against ecos with no output, both fresh processes: {ecos_process / cli:.2f}x faster")


if __name__ == "__main__":
    main()
