"""This tree against another commit's, measured side by side: whole runs through the Python FMUs.

Each measurement runs in a fresh process of each tree in turn (``--rounds`` times, alternated,
so that both see the same machine load), and the best of the rounds is printed with the ratio
this tree / the other. A process builds its FMUs into a folder of its tree's own
(``HOPPER_COSIM_BUILD_DIR``), warms up with one run, then times one whole ``Master.run`` of the
soft scenario at 1 kHz for 10 s, in process (opening the FMUs, instantiation, initialization,
stepping, freeing), for the thesis law and the passive hopper, FMI 2 and FMI 3. Then the ecos
command line (the ecospy wheel's native program) on the soft SSP each tree exports, 10 s at
1 ms without output, with its threads and with one, in a bare environment.

    python benchmarks/bench_side_by_side.py --other-tree ../old --other-python ../old-venv/bin/python

``--other-tree`` is a checkout of the other commit (``git worktree add ../old d4e1916``) and
``--other-python`` the interpreter of a virtualenv it is installed in (``pip install -e ../old``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine

HERE = Path(__file__).resolve().parents[1]

_WHOLE_RUN = """
import time
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
system = prepare_system("soft", {controller!r}, stop_time={stop_time!r}, fmi_version={version!r})
Master(system).run()
started = time.perf_counter()
Master(system).run()
print(time.perf_counter() - started)
"""

MEASUREMENTS = {
    f"soft 10 s, {controller}, FMI {version}": _WHOLE_RUN.format(controller=controller, stop_time=10.0, version=version)
    for controller in ("force", "passive") for version in ("2", "3")
}

# The soft SSP as the tree exports it (its FMUs, its loader), for the ecos command line.
_EXPORT_SSP = """
import sys
from cosim.hopper.systems import prepare_system
from cosim.system.ssp import export_ssp
print(export_ssp(prepare_system("soft", "force", step_size=1e-3), sys.argv[1]))
"""


def _run(code: str, tree: Path, python: str, build_dir: Path, *arguments: str) -> str:
    environment = {**os.environ, "PYTHONPATH": str(tree), "HOPPER_COSIM_BUILD_DIR": str(build_dir)}
    done = subprocess.run([python, "-c", code, *arguments], cwd=tree, env=environment, capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: the measurement failed:\n{done.stderr[-2000:]}")
    return done.stdout.split()[-1]


def measure(code: str, tree: Path, python: str, build_dir: Path) -> float:
    """Seconds printed by ``code`` run by ``python`` in ``tree``."""
    return float(_run(code, tree, python, build_dir))


def ecos_seconds(ecos: Path, ssp: Path, folder: Path, options: list[str]) -> float:
    """Wall time of the ecos command line on ``ssp`` for 10 s at 1 ms, without output, in a
    bare environment (no Python variables: the FMUs' loader brings their CPython in)."""
    from bench_engines import PARAMETER_SET

    command = [str(ecos), "simulate", "--path", str(ssp), "--stepSize", "0.001", "--stopTime", "10.0",
               "--parameterSet", PARAMETER_SET, "--noCsv", *options]
    bare = {"PATH": "/usr/bin:/bin", "HOME": str(folder), "TMPDIR": str(folder), "LD_LIBRARY_PATH": str(ecos.parent)}
    started = time.perf_counter()
    subprocess.run(command, cwd=folder, check=True, capture_output=True, env=bare)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other-tree", type=Path, required=True, help="a checkout of the commit to compare with")
    parser.add_argument("--other-python", default=sys.executable, help="the interpreter of that checkout's virtualenv")
    parser.add_argument("--rounds", type=int, default=5, help="alternated rounds; the best of them is printed")
    parser.add_argument("--only", help="only the measurements whose name contains this")
    arguments = parser.parse_args()
    trees = {"this tree": (HERE, sys.executable), "other tree": (arguments.other_tree.resolve(), arguments.other_python)}
    print(machine())
    print(f"other tree: {arguments.other_tree.resolve()}; best of {arguments.rounds} alternated rounds")
    print(f"{'measurement':32s} {'this [s]':>10s} {'other [s]':>10s} {'this/other':>10s}")
    with tempfile.TemporaryDirectory(prefix="hopper-side-by-side-") as scratch:
        builds = {name: Path(scratch) / name.replace(" ", "-") for name in trees}
        for label, code in MEASUREMENTS.items():
            if arguments.only and arguments.only not in label:
                continue
            best = {name: float("inf") for name in trees}
            for _ in range(arguments.rounds):
                for name, (tree, python) in trees.items():
                    best[name] = min(best[name], measure(code, tree, python, builds[name]))
            report(label, best)
        if arguments.only and "ecos" not in arguments.only:
            return
        from bench_engines import ecos_cli

        scratch_folder = Path(scratch)
        ecos = ecos_cli(scratch_folder)
        if ecos is None:
            print("ecos command line: not available (the test extra's ecospy and tbb wheels)")
            return
        ssps = {name: Path(_run(_EXPORT_SSP, tree, python, builds[name], str(scratch_folder / f"{name}.ssp".replace(" ", "-"))))
                for name, (tree, python) in trees.items()}
        for label, options in (("ecos command line, threads", []), ("ecos command line, one thread", ["--noParallel"])):
            for name in trees:
                ecos_seconds(ecos, ssps[name], scratch_folder, options)  # unpacked once, as a user's second run
            best = {name: float("inf") for name in trees}
            for _ in range(arguments.rounds):
                for name in trees:
                    best[name] = min(best[name], ecos_seconds(ecos, ssps[name], scratch_folder, options))
            report(label + ", soft SSP 10 s, --noCsv", best)


def report(label: str, best: dict[str, float]) -> None:
    ratio = best["this tree"] / best["other tree"]
    print(f"{label:32s} {best['this tree']:10.3f} {best['other tree']:10.3f} {ratio:10.2f}", flush=True)


if __name__ == "__main__":
    main()
