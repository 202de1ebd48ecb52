"""Grids: the cartesian product of parameter values, terrain seeds and step sizes, one tidy row
of metrics per run (``sweep.csv``) and a plot (``sweep.png``)."""

from __future__ import annotations

import itertools
from pathlib import Path

from cosim.errors import SystemDescriptionError
from cosim.files import save_figure, write_atomically
from cosim.studies.tasks import CosimTask, run_cosim_task
from cosim.system.presets import parse_value, split_assignment

__all__ = ["parse_grid", "parse_seeds", "grid_study", "write_grid", "GRID_METRICS"]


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
               executor, coupling: str = "gauss-seidel", assignments: tuple[str, ...] = ()) -> dict:
    """Every combination of grid values, seeds and steps; returns ``names`` and tidy ``rows``."""
    keys = list(grid)
    combinations = list(itertools.product(*(grid[k] for k in keys))) if keys else [()]
    seed_list = seeds if seeds else [None]
    tasks = []
    for values in combinations:
        for seed in seed_list:
            for h in step_sizes:
                sets = list(assignments) + [f"{k}={v}" for k, v in zip(keys, values)]
                run_scenario = scenario
                if seed is not None:
                    run_scenario = "random"
                    sets.append(f"ground.terrain_seed={seed}")
                tasks.append(CosimTask(run_scenario, controller, h, coupling, tuple(sets), None, False,
                                       (values, seed, h)))
    outcomes = executor.map(run_cosim_task, tasks)
    rows = []
    for outcome in outcomes:
        values, seed, h = outcome.task.label
        row = {"scenario": outcome.task.scenario, "controller": controller, "coupling": coupling, "step_size": h,
               **dict(zip(keys, values)), "terrain_seed": seed if seed is not None else ""}
        for name in GRID_METRICS:
            row[name] = outcome.metrics.get(name, float("nan"))
        row["hops"] = len(outcome.metrics.get("hops", []))
        row["wall_time_s"] = outcome.wall_time
        row["error"] = outcome.error or ""
        rows.append(row)
    return {"keys": keys, "rows": rows}


def write_grid(study: dict, out_dir: Path) -> list[Path]:
    """``sweep.csv`` (tidy: one row per run) and ``sweep.png`` into ``out_dir``."""
    import csv as csv_module
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = study["rows"]
    names = list(rows[0]) if rows else []
    buffer = io.StringIO()
    writer = csv_module.DictWriter(buffer, fieldnames=names, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    target = write_atomically(out_dir / "sweep.csv", buffer.getvalue())

    figure, axis = plt.subplots(figsize=(7, 4.5))
    keys = study["keys"]
    good = [r for r in rows if not r["error"]]
    if keys:
        x_key = keys[0]
        others = sorted({tuple(r[k] for k in keys[1:]) + (r["step_size"],) for r in good})
        for other in others:
            chosen = [r for r in good if tuple(r[k] for k in keys[1:]) + (r["step_size"],) == other]
            chosen.sort(key=lambda r: r[x_key])
            label = ", ".join(f"{k}={v}" for k, v in zip(keys[1:] + ["h"], other))
            axis.plot([r[x_key] for r in chosen], [r["max_body_error_mm"] for r in chosen], marker="o", label=label)
        axis.set_xlabel(x_key)
        if all(isinstance(r[x_key], (int, float)) and r[x_key] > 0 for r in good):
            axis.set_xscale("log")
        axis.legend(fontsize=7)
    else:
        axis.hist([r["max_body_error_mm"] for r in good], bins=min(30, max(5, len(good) // 3)), color="tab:blue")
        axis.set_xlabel("max CoM deviation from the nominal hopper [mm]")
        axis.set_ylabel("runs")
    if keys:
        axis.set_ylabel("max CoM deviation from the nominal hopper [mm]")
    axis.set_title(f"{len(rows)} runs" + (f", {sum(1 for r in rows if r['error'])} failed" if any(r["error"] for r in rows) else ""))
    axis.grid(alpha=0.3)
    png = save_figure(figure, out_dir / "sweep.png")
    return [target, png]
