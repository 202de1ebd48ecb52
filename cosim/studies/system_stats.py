"""Grids and uncertainty boxes of any system, judged by its outputs.

A system that is not our hopper has no metrics of ours. Each run is therefore judged by the
outputs asked for: for each output its smallest and largest value, its final value, and its
largest deviation from the nominal run (the system with its own start values, on the nominal
run's grid). A run that failed is a row with its error, and the others still complete.
"""

from __future__ import annotations

import itertools

import numpy as np

from cosim.studies.system_runs import SystemOutcome, SystemTask, run_system_task, shippable
from cosim.system.spec import SystemSpec

__all__ = ["output_statistics", "system_grid_study", "system_box_study", "STATISTICS"]

STATISTICS = ("min", "max", "final", "max_deviation")


def output_statistics(outcome: SystemOutcome, nominal: SystemOutcome | None, outputs: list[str]) -> dict[str, float]:
    """``OUTPUT:min``, ``:max``, ``:final`` and ``:max_deviation`` (from ``nominal``, NaN
    without one) of one run."""
    row = {}
    for name in outputs:
        values = outcome.values[name]
        row[f"{name}:min"], row[f"{name}:max"], row[f"{name}:final"] = float(values.min()), float(values.max()), float(values[-1])
        if nominal is None or nominal.error is not None:
            row[f"{name}:max_deviation"] = float("nan")
        else:
            shared = min(len(outcome.time), len(nominal.time))
            row[f"{name}:max_deviation"] = float(np.max(np.abs(values[:shared] - np.interp(outcome.time[:shared], nominal.time,
                                                                                           nominal.values[name]))))
    return row


def _judged(outcomes: list[SystemOutcome], outputs: list[str], labels: list[dict]) -> list[dict]:
    """The rows of a study whose first outcome is the nominal run."""
    nominal, *runs = outcomes
    rows = []
    for outcome, label in zip(runs, labels):
        row = dict(label)
        if outcome.error is None:
            row.update(output_statistics(outcome, nominal, outputs))
        else:
            row.update({f"{name}:{kind}": float("nan") for name in outputs for kind in STATISTICS})
        row["wall_time_s"], row["error"] = outcome.wall_time, outcome.error or ""
        rows.append(row)
    return rows


def system_grid_study(system: SystemSpec, grid: dict[str, list], executor, outputs: list[str], step_sizes: list[float] = ()) -> dict:
    """Every combination of ``grid`` (``{"inst.var": [values]}``) at each step (default the
    system's), judged by ``outputs``; the nominal run is the system as it is."""
    shipped, _ = shippable(system)
    keys = list(grid)
    steps = list(step_sizes) or [None]
    points = [(values, h) for values in itertools.product(*(grid[k] for k in keys)) for h in steps]
    tasks = [SystemTask(shipped, None, (), tuple(outputs), ("nominal",))]
    tasks += [SystemTask(shipped, h, tuple(zip(keys, values)), tuple(outputs), ("point", i)) for i, (values, h) in enumerate(points)]
    labels = [{"step_size": h if h is not None else system.experiment.step, **dict(zip(keys, values))} for values, h in points]
    return {"rows": _judged(executor.map(run_system_task, tasks), outputs, labels), "keys": keys, "outputs": list(outputs)}


def system_box_study(system: SystemSpec, box: dict[str, tuple[float, float]], executor, outputs: list[str], *,
                     corners: bool = True, samples: int = 0, sampling: str = "lhs", seed: int = 0) -> dict:
    """The box's corners and seeded samples (:func:`cosim.studies.robustness.study_cases`),
    judged by ``outputs`` against the nominal run."""
    from cosim.studies.robustness import study_cases

    shipped, _ = shippable(system)
    cases = study_cases(box, corners=corners, samples=samples, sampling=sampling, seed=seed)
    tasks = [SystemTask(shipped, None, (), tuple(outputs), ("nominal",))]
    tasks += [SystemTask(shipped, None, tuple(values.items()), tuple(outputs), (kind, index)) for kind, index, values in cases]
    labels = [{"case": kind, "index": index, **values} for kind, index, values in cases]
    return {"rows": _judged(executor.map(run_system_task, tasks), outputs, labels), "box": box, "outputs": list(outputs)}
