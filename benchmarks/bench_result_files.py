"""Writing a run's results: the CSV writer against the straightforward one it replaced, and the
binary formats, on a 20 s force-controlled run at 1 kHz (20,001 rows).

The straightforward writer (one Python call per value, kept here as the reference) and ours
must give byte-identical files; the script checks that before it prints the ratio.

    python benchmarks/bench_result_files.py
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from _common import best_of, machine

from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system


def _cell(value: float) -> str:
    if math.isfinite(value) and value == int(value) and abs(value) <= 2**53:
        return str(int(value))
    return repr(float(value))


def reference_csv(path: Path, result) -> None:
    """The writer as it was: a formatting call per value, a join per row."""
    names = ["time", *result.columns]
    columns = [result.time, *result.columns.values()]
    with open(path, "w", newline="") as stream:
        stream.write(",".join(names) + "\n")
        for row in zip(*(c.astype(float).tolist() for c in columns)):
            stream.write(",".join(_cell(v) for v in row) + "\n")


def main() -> None:
    print(f"machine: {machine()}")
    result = Master(prepare_system("soft", "force", step_size=1e-3, stop_time=20.0)).run()
    print(f"result: {len(result.time)} rows, {len(result.columns)} columns")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        old, new = folder / "reference.csv", folder / "ours.csv"
        reference_csv(old, result)
        result.to_csv(new)
        assert old.read_bytes() == new.read_bytes(), "the CSV writers disagree"
        t_old = best_of(lambda: reference_csv(old, result), 3)
        t_new = best_of(lambda: result.to_csv(new), 3)
        print(f"CSV, one call per value (reference) {1e3 * t_old:8.1f} ms")
        print(f"CSV, whole columns (ours)           {1e3 * t_new:8.1f} ms   {t_old / t_new:.2f}x faster, byte-identical")
        for suffix in (".npz", ".mat"):
            target = folder / f"ours{suffix}"
            t = best_of(lambda target=target: result.save(target), 3)
            print(f"{suffix:<35} {1e3 * t:8.1f} ms   {t_old / t:.2f}x faster than the reference CSV, "
                  f"{target.stat().st_size / 1e6:.1f} MB (CSV {new.stat().st_size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
