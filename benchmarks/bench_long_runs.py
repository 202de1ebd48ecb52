"""Peak memory of long runs: ``run drop --stop-time T --output long.EXT`` for T = 60 s and 600 s,
each in a fresh process, CSV and ``.npz``; then whether the streamed 600 s result loads and
equals the same run kept whole in memory (the Python API, no stream).

    python benchmarks/bench_long_runs.py [--commit-tree DIR]

``--commit-tree DIR`` also measures the code checked out in DIR (another commit's tree, e.g.
``git worktree add DIR d4e1916``), run by this interpreter with DIR first on ``sys.path``, side
by side with this tree's. Prints peak resident memory [MB] and the 600 s / 60 s ratio.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

# The child's peak resident size, from a parent that waits for it alone [kB on Linux].
_MEASURE = """
import resource, subprocess, sys
subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def peak_mb(tree: Path, stop: float, output: Path) -> float:
    """Peak memory [MB] of one ``run`` of the code in ``tree``."""
    command = [sys.executable, "-c", "import sys; sys.argv[0] = 'hopper-cosim'; from cosim.cli import console_main; console_main()",
               "run", "drop", "--stop-time", f"{stop:g}", "--output", str(output)]
    # Run from the tree itself: ``python -c`` puts the working folder first on sys.path.
    env = {**os.environ, "PYTHONPATH": str(tree)}
    text = subprocess.run([sys.executable, "-c", _MEASURE, *command], env=env, cwd=tree, check=True, capture_output=True,
                          text=True).stdout
    return int(text.split()[-1]) / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--commit-tree", type=Path, help="another commit's tree to measure beside this one")
    args = parser.parse_args()
    trees = [("this tree", HERE)] + ([("commit tree", args.commit_tree.resolve())] if args.commit_tree else [])
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        for label, tree in trees:
            imported = subprocess.run([sys.executable, "-c", "import cosim; print(cosim.__file__)"], cwd=tree, capture_output=True,
                                      text=True, env={**os.environ, "PYTHONPATH": str(tree)}).stdout.strip()
            print(f"{label}: {imported}")
            for suffix in (".csv", ".npz"):
                short = peak_mb(tree, 60.0, folder / f"short{suffix}")
                long = peak_mb(tree, 600.0, folder / f"long{suffix}")
                print(f"{label:<12} {suffix:<5} 60 s: {short:6.1f} MB   600 s: {long:6.1f} MB   ratio {long / short:.2f}")
        sys.path.insert(0, str(HERE))
        from cosim.engine.master import Master
        from cosim.hopper.systems import prepare_system
        from cosim.result import load_result

        whole = Master(prepare_system("drop", stop_time=600.0)).run()
        for suffix in (".csv", ".npz"):
            streamed = load_result(folder / f"long{suffix}") if len(trees) == 1 else None
            if streamed is None:  # the last tree measured wrote these; measure this tree's again
                peak_mb(HERE, 600.0, folder / f"long{suffix}")
                streamed = load_result(folder / f"long{suffix}")
            same = streamed.time.tolist() == whole.time.tolist() and all(
                streamed[name].tolist() == whole[name].tolist() for name in whole.columns)
            print(f"600 s {suffix}: {len(streamed.time)} rows, equal to the run kept whole: {same}")


if __name__ == "__main__":
    main()
