"""Grids: the cartesian product of parameter values, terrain seeds and step sizes, one tidy row
of metrics per run (``sweep.csv``) and a plot (``sweep.png``)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from cosim.analysis.physical import CHECK_NAMES
from cosim.errors import SystemDescriptionError
from cosim.files import save_figure, write_rows_atomically
from cosim.studies.tasks import CosimTask, controller_label, run_cosim_task
from cosim.system.assignments import parse_value, split_assignment

__all__ = ["parse_grid", "parse_seeds", "grid_study", "write_grid", "GRID_METRICS", "invalid_runs", "is_physically_valid"]


def parse_grid(texts: list[str]) -> dict[str, list]:
    """``--grid plant.reflected_inertia=0.03,0.1,0.3`` into ``{"plant.reflected_inertia": [0.03, 0.1, 0.3]}``."""
    grid, problems = {}, []
    for text in texts:
        try:
            instance, variable, values = split_assignment(text, "--grid", "V1,V2,...")
        except SystemDescriptionError as error:
            problems += error.problems
            continue
        if not values:
            problems.append(f"--grid {text!r}: expected instance.variable=V1,V2,...")
            continue
        key = f"{instance}.{variable}"
        grid[key] = [parse_value(v, key) for v in values.split(",") if v.strip()]
    if problems:
        raise SystemDescriptionError(problems)
    return grid


def parse_seeds(text: str) -> list[int]:
    """``0..99`` (inclusive) or ``1,5,9`` into a list of seeds."""
    try:
        if ".." in text:
            low, high = text.split("..")
            seeds = list(range(int(low), int(high) + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise SystemDescriptionError(f"--terrain-seeds {text!r}: expected FIRST..LAST or a comma list of integers") from None
    if not seeds:
        raise SystemDescriptionError(f"--terrain-seeds {text!r}: no seeds")
    return seeds


GRID_METRICS = ("max_body_error_mm", "rms_body_error_mm", "rms_force_error", "last_apex_phase_shift_ms",
                 "motor_positive_work", "motor_negative_work", "peak_motor_torque", "time_in_saturation",
                 "spring_work_share")


def grid_study(scenario: str, controller: str, grid: dict[str, list], seeds: list[int] | None, step_sizes: list[float],
               executor, coupling: str = "gauss-seidel", assignments: tuple[str, ...] = (), sensors: bool = False,
               fmi_version: str = "2", fmus: tuple[tuple[str, str], ...] = ()) -> dict:
    """Every combination of grid values, seeds and steps; returns ``names`` and tidy ``rows``
    (``sensors``: with the Sensors FMU, :mod:`cosim.hopper.sensors`; ``fmi_version``: of our Python FMUs;
    ``fmus``: components swapped for FMUs of the bundle, as :class:`~cosim.studies.tasks.CosimTask` takes them)."""
    keys = list(grid)
    combinations = list(itertools.product(*(grid[k] for k in keys))) if keys else [()]
    seed_list = seeds if seeds else [None]
    tasks = []
    for values in combinations:
        for seed in seed_list:
            for h in step_sizes:
                sets = list(assignments) + [f"{k}={v}" for k, v in zip(keys, values)]
                if seed is not None:
                    sets.append(f"ground.terrain_seed={seed}")
                tasks.append(CosimTask(scenario, controller, h, coupling, tuple(sets), None, False, (values, seed, h), sensors,
                                       fmus=fmus, fmi_version=fmi_version))
    outcomes = executor.map(run_cosim_task, tasks)
    label = controller_label(controller, fmus)
    rows = []
    for outcome in outcomes:
        values, seed, h = outcome.task.label
        row = {"scenario": outcome.task.scenario, "controller": label, "coupling": coupling, "step_size": h,
               **dict(zip(keys, values)), "terrain_seed": seed if seed is not None else ""}
        for name in GRID_METRICS:
            row[name] = outcome.metrics.get(name, float("nan"))
        row["hops"] = len(outcome.metrics.get("hops", []))
        invalid = outcome.metrics.get("invalid", {})
        for check in CHECK_NAMES:
            row[f"{check}_s"] = invalid.get(check, float("nan"))
        row["physically_valid"] = "" if outcome.error else int(is_physically_valid(row))
        row["wall_time_s"] = outcome.wall_time
        row["error"] = outcome.error or ""
        rows.append(row)
    return {"keys": keys, "rows": rows, "scenario": scenario, "controller": controller}


def is_physically_valid(row: dict) -> bool:
    """True when the run of ``row`` never entered a physically invalid state."""
    return all(row[f"{check}_s"] == 0 for check in CHECK_NAMES)


def invalid_runs(study: dict) -> list[str]:
    """One line per run that completed in a physically invalid state: its settings and what
    went wrong for how long, for the terminal."""
    lines = []
    for row in study["rows"]:
        if row["error"] or row["physically_valid"]:
            continue
        settings = ", ".join(f"{k}={row[k]}" for k in study["keys"]) or f"seed {row['terrain_seed']}"
        what = ", ".join(f"{check.replace('_', ' ')} {row[f'{check}_s']:.3g} s" for check in CHECK_NAMES if row[f"{check}_s"])
        lines.append(f"{settings} (h = {row['step_size']:g} s): {what}")
    return lines


def write_grid(study: dict, out_dir: Path, units: dict[str, str] | None = None) -> list[Path]:
    """``sweep.csv`` (tidy: one row per run) and ``sweep.png`` into ``out_dir``; ``units`` of
    the swept variables label the plot's axis."""
    out_dir.mkdir(parents=True, exist_ok=True)
    target = write_rows_atomically(out_dir / "sweep.csv", study["rows"])

    png = save_figure(_grid_figure(study, units or {}), out_dir / "sweep.png")
    return [target, png]


def _label(key: str, units: dict[str, str]) -> str:
    unit = units.get(key, "")
    return f"{key} [{unit}]" if unit else key


def _grid_figure(study: dict, units: dict[str, str]):
    """Max CoM deviation against the first swept value, one line per combination of the
    others; runs in a physically invalid state are marked with a red cross."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, keys = study["rows"], study["keys"]
    good = [r for r in rows if not r["error"]]
    invalid = [r for r in good if not r["physically_valid"]]
    figure, axis = plt.subplots(figsize=(7.5, 4.8))
    what = f"{study.get('scenario', '?')} scenario, {study.get('controller', '?')} controller"
    if keys:
        x_key = keys[0]
        others = sorted({tuple(r[k] for k in keys[1:]) + (r["step_size"],) for r in good})
        for other in others:
            chosen = sorted((r for r in good if tuple(r[k] for k in keys[1:]) + (r["step_size"],) == other), key=lambda r: r[x_key])
            label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in zip(keys[1:] + ["h"], other))
            axis.plot([r[x_key] for r in chosen], [r["max_body_error_mm"] for r in chosen], marker="o", label=label)
        if invalid:
            axis.plot([r[x_key] for r in invalid], [r["max_body_error_mm"] for r in invalid], "x", color="red", markersize=11,
                      markeredgewidth=2, linestyle="none", label="physically invalid (see sweep.csv)")
        numeric = all(isinstance(r[x_key], (int, float)) and not isinstance(r[x_key], bool) for r in good)
        if numeric and good and all(r[x_key] > 0 for r in good):
            axis.set_xscale("log")
        if numeric and good:
            ticks = sorted({r[x_key] for r in good})
            axis.set_xticks(ticks, [f"{t:g}" for t in ticks])
            axis.minorticks_off()
        errors = [r["max_body_error_mm"] for r in good]
        if errors and min(errors) > 0 and max(errors) > 30 * min(errors):
            # A few runs far off (a leg driven through the ground) would flatten the rest on a linear axis.
            axis.set_yscale("log")
        axis.set_xlabel(_label(x_key, units))
        axis.set_ylabel("max CoM deviation from the nominal hopper [mm]" + (" (log scale)" if axis.get_yscale() == "log" else ""))
        axis.set_title(f"Sweep of {' x '.join(keys)}: {what}", fontsize=10)
        axis.legend(fontsize=7, loc="best")
    else:
        valid = [r["max_body_error_mm"] for r in good if r["physically_valid"]]
        flagged = [r["max_body_error_mm"] for r in invalid]
        edges = np.histogram_bin_edges(valid + flagged, bins=min(30, max(5, len(good) // 3))) if good else 5
        axis.hist([valid, flagged], bins=edges, stacked=True, color=["tab:blue", "red"],
                  label=["physically valid", "physically invalid (see sweep.csv)"])
        axis.legend(fontsize=7)
        seeds = [r["terrain_seed"] for r in rows if r["terrain_seed"] != ""]
        swept = f"terrain seeds {min(seeds)}..{max(seeds)}" if seeds else "step sizes"
        axis.set_title(f"Sweep of {swept}: {what}", fontsize=10)
        axis.set_xlabel("max CoM deviation from the nominal hopper [mm]")
        axis.set_ylabel("runs")
    failed = sum(1 for r in rows if r["error"])
    note = f"{len(rows)} runs" + (f", {failed} failed" if failed else "") + (f", {len(invalid)} physically invalid" if invalid else "")
    axis.set_title(f"{axis.get_title()}\n{note}", fontsize=10)
    axis.grid(alpha=0.3)
    return figure
