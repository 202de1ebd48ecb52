"""Sweep speed-up on 2 worker processes against 1 (same tasks, same numbers).

    python benchmarks/bench_sweep_speedup.py
"""

from __future__ import annotations

import time

from _common import machine

from cosim.fmi.builtin import resolve_builtin
from cosim.studies.executors import LocalExecutor, bundle_fmus
from cosim.studies.grid import grid_study

GRID = {"plant.reflected_inertia": [0.03, 0.1, 0.3, 1.0], "ground.drop_depth": [0.02, 0.03, 0.04, 0.05]}


def main() -> None:
    bundle = bundle_fmus([resolve_builtin(f"builtin:{n}") for n in ("HopperPlant", "Ground", "ForceController", "ForceControllerC")])
    results, times = {}, {}
    for processes in (1, 2):
        with LocalExecutor(bundle, processes=processes) as executor:
            # Warm every worker (each opens its FMUs once), so both timings are of the sweep alone.
            grid_study("drop", "force", {"plant.reflected_inertia": [1.0] * processes}, None, [1e-3], executor)
            started = time.perf_counter()
            results[processes] = grid_study("drop", "force", GRID, None, [1e-3], executor)
            times[processes] = time.perf_counter() - started

    def numbers(study):  # repr, so that a NaN metric (no apex in the run) equals itself
        return [{k: repr(v) for k, v in row.items() if k != "wall_time_s"} for row in study["rows"]]

    same = numbers(results[1]) == numbers(results[2])
    print(f"machine: {machine()}")
    print(f"{len(results[1]['rows'])} force-controlled drop runs at 1 kHz: 1 process {times[1]:.2f} s, "
          f"2 processes {times[2]:.2f} s, speed-up {times[1] / times[2]:.2f}x; identical numbers: {same}")


if __name__ == "__main__":
    main()
