"""Sweeps: step-size sensitivity against the monolithic reference, and grids of parameters.

``sensitivity_study`` runs one scenario through the FMUs at each communication step and the
reference once, and measures what the step does to the answer: CoM, toe-force, peak-force and
event-time errors, motor work, wall time, the observed order of convergence (least-squares slope
of log error against log step), and the largest step at which the disturbance is still
rejected by the reproduction report's criteria (claims 3 and 5).

``grid_study`` runs the cartesian product of parameter values (``plant.reflected_inertia=...``),
terrain seeds and step sizes, and writes one tidy row of metrics per run.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.analysis.claims import drop_is_rejected, soft_is_rejected
from cosim.errors import CosimError
from cosim.engine.master import Master
from cosim.analysis.metrics import compute_metrics
from cosim.result import SimulationResult, save_figure, write_atomically, write_csv_atomically
from cosim.system.presets import prepare_system

__all__ = ["CosimTask", "CosimOutcome", "run_cosim_task", "sensitivity_study", "grid_study", "observed_order",
           "parse_grid", "parse_seeds"]

_KEPT = ("plant.body_height", "plant.spring_force", "plant.motor_angle", "plant.in_contact", "plant.motor_power",
         "plant.applied_motor_torque", "plant.spring_power", "plant.spring_deflection", "plant.body_velocity",
         "plant.stance_peak_force", "plant.touchdown_count", "plant.last_touchdown_time", "plant.liftoff_count",
         "plant.last_liftoff_time", "plant.apex_count", "plant.last_apex_time", "plant.last_apex_height")


@dataclass(frozen=True)
class CosimTask:
    """One co-simulation run of a sweep (picklable, so it can go to any worker)."""

    scenario: str
    controller: str
    step_size: float
    coupling: str = "gauss-seidel"
    assignments: tuple[str, ...] = ()
    stop_time: float | None = None
    keep_trajectory: bool = False
    label: tuple = ()


@dataclass
class CosimOutcome:
    """What a worker sends back: metrics, wall time, optionally the plant's trajectory."""

    task: CosimTask
    metrics: dict = field(default_factory=dict)
    wall_time: float = float("nan")
    trajectory: dict | None = None
    error: str | None = None


def run_cosim_task(task: CosimTask, fmu_folder: Path) -> CosimOutcome:
    """Run one task with the FMUs in ``fmu_folder`` (no build, no shared directory)."""
    from cosim.analysis.cases import nominal_from_start_values

    try:
        system = prepare_system(task.scenario, task.controller, step_size=task.step_size, stop_time=task.stop_time,
                                coupling=task.coupling, assignments=list(task.assignments))
        for component in system.components:
            if component.fmu.startswith("builtin:"):
                system = system.with_fmu(component.name, str(Path(fmu_folder) / f"{component.fmu[8:]}.fmu"))
        started = time.perf_counter()
        result = Master(system).run()
        wall = time.perf_counter() - started
        plant = next(c for c in system.components if c.name == "plant")
        nominal = nominal_from_start_values(dict(plant.start))
        metrics = compute_metrics(result, nominal, float(plant.start.get("motor_torque_limit", 25.0)))
    except (CosimError, ValueError) as error:
        return CosimOutcome(task, error=str(error).splitlines()[0])
    trajectory = None
    if task.keep_trajectory:
        trajectory = {"time": result.time, **{name: result[name] for name in _KEPT if name in result.columns}}
    return CosimOutcome(task, metrics.as_dict() | {"hops": [vars(h) for h in metrics.hops]}, wall, trajectory)


def observed_order(steps: list[float], errors: list[float]) -> float:
    """Least-squares slope of log(error) against log(step): the observed order of convergence."""
    pairs = [(math.log(h), math.log(e)) for h, e in zip(steps, errors) if e > 0 and math.isfinite(e)]
    if len(pairs) < 2:
        return float("nan")
    x, y = np.array(pairs).T
    return float(np.polyfit(x, y, 1)[0])


def _result_of(trajectory: dict) -> SimulationResult:
    return SimulationResult(trajectory["time"], {k: v for k, v in trajectory.items() if k != "time"})


def sensitivity_study(scenario: str, controller: str, step_sizes: list[float], executor, coupling: str = "gauss-seidel",
                      assignments: tuple[str, ...] = ()) -> dict:
    """Co-simulate ``scenario`` at every step and compare with the reference.

    Returns
    -------
    dict
        ``rows`` (one dict per step, ascending step), ``order_rms`` and ``order_max`` (observed
        orders), ``largest_rejecting_step`` (None if no step rejects) and ``criterion``.
    """
    from cosim.analysis.cases import reference_case
    from cosim.analysis.reference.simulate import simulate_reference

    steps = sorted(set(float(h) for h in step_sizes))
    reference_assignments = [a for a in assignments if not a.startswith("ground.scenario")]
    case = reference_case(scenario, "force", reference_assignments)
    stop = 3.0 * case.nominal.period
    reference = simulate_reference(case.plant, case.schedule, case.controller, stop)
    reference_metrics = compute_metrics(reference, case.nominal, case.plant.motor_torque_limit)
    passive_case = reference_case(scenario, "passive", [a for a in reference_assignments if not a.startswith("controller.")])
    passive = compute_metrics(simulate_reference(passive_case.plant, passive_case.schedule, None, stop), passive_case.nominal)
    tasks = [CosimTask(scenario, controller, h, coupling, tuple(assignments), None, True) for h in steps]
    outcomes = executor.map(run_cosim_task, tasks)
    amplitude = case.nominal.initial_body_height - case.nominal.minimum_body_height
    rows = []
    for h, outcome in zip(steps, outcomes):
        if outcome.error:
            rows.append({"step_size": h, "error": outcome.error})
            continue
        run = _result_of(outcome.trajectory)
        t = run.time
        dy = run["plant.body_height"] - np.interp(t, reference.time, reference["plant.body_height"])
        df = run["plant.spring_force"] - np.interp(t, reference.time, reference["plant.spring_force"])
        duration = t[-1] - t[0]
        metrics = compute_metrics(run, case.nominal, case.plant.motor_torque_limit)
        pairs = list(zip(metrics.hops, reference_metrics.hops))
        touchdown = [abs(a.touchdown_time - b.touchdown_time) for a, b in pairs]
        liftoff = [abs(a.liftoff_time - b.liftoff_time) for a, b in pairs
                   if math.isfinite(a.liftoff_time) and math.isfinite(b.liftoff_time)]
        peaks = [abs(a.peak_force - b.peak_force) for a, b in pairs]
        if scenario == "drop":
            rejected = drop_is_rejected(metrics, passive)
        elif scenario == "soft":
            rejected = soft_is_rejected(metrics, run, passive)
        else:  # undisturbed: claim 1, the controlled hopper stays the passive one
            rejected = bool(np.abs(dy).max() < 0.01 * amplitude)
        rows.append({
            "step_size": h,
            "max_body_error_mm": 1e3 * float(np.abs(dy).max()),
            "rms_body_error_mm": 1e3 * float(np.sqrt(np.trapezoid(dy**2, t) / duration)),
            "rms_force_error_N": float(np.sqrt(np.trapezoid(df**2, t) / duration)),
            "peak_force_error_N": max(peaks) if peaks else float("nan"),
            "touchdown_time_error_ms": 1e3 * max(touchdown) if touchdown else float("nan"),
            "liftoff_time_error_ms": 1e3 * max(liftoff) if liftoff else float("nan"),
            "hop_count_difference": len(metrics.hops) - len(reference_metrics.hops),
            "motor_positive_work_J": metrics.motor_positive_work,
            "motor_negative_work_J": metrics.motor_negative_work,
            "wall_time_s": outcome.wall_time,
            "disturbance_rejected": rejected,
            "error": "",
        })
    good = [r for r in rows if not r.get("error")]
    rejecting = [r["step_size"] for r in good if r["disturbance_rejected"]]
    return {
        "scenario": scenario, "controller": controller, "coupling": coupling, "rows": rows,
        "order_rms": observed_order([r["step_size"] for r in good], [r["rms_body_error_mm"] for r in good]),
        "order_max": observed_order([r["step_size"] for r in good], [r["max_body_error_mm"] for r in good]),
        "largest_rejecting_step": max(rejecting) if rejecting else None,
        "criterion": {"drop": "claim 3 of the report", "soft": "claim 5 of the report",
                      "undisturbed": "claim 1: within 1 % of the hop amplitude of the passive hopper"}.get(scenario, ""),
    }


def write_sensitivity(study: dict, out_dir: Path) -> list[Path]:
    """``sensitivity.csv`` and ``sensitivity.png`` into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = study["rows"]
    names = ["step_size", "max_body_error_mm", "rms_body_error_mm", "rms_force_error_N", "peak_force_error_N",
             "touchdown_time_error_ms", "liftoff_time_error_ms", "hop_count_difference", "motor_positive_work_J",
             "motor_negative_work_J", "wall_time_s", "disturbance_rejected"]
    columns = [[float(r.get(n, float("nan"))) if not isinstance(r.get(n), bool) else float(r[n]) for r in rows] for n in names]
    csv = write_csv_atomically(out_dir / "sensitivity.csv", names, [np.array(c) for c in columns])
    good = [r for r in rows if not r.get("error")]
    figure, axis = plt.subplots(figsize=(7, 5))
    h = np.array([r["step_size"] for r in good])
    for key, label, marker in (("max_body_error_mm", "max |y - y_ref|", "o"), ("rms_body_error_mm", "RMS |y - y_ref|", "s")):
        axis.loglog(1e3 * h, [r[key] for r in good], marker=marker, label=label)
    if len(h):
        guide = np.array([r["rms_body_error_mm"] for r in good])
        axis.loglog(1e3 * h, guide[-1] * h / h[-1], "k:", lw=1, label="first order")
        rejected = [r for r in good if r["disturbance_rejected"]]
        axis.scatter([1e3 * r["step_size"] for r in rejected], [r["max_body_error_mm"] for r in rejected],
                     facecolors="none", edgecolors="tab:green", s=160, label="disturbance rejected")
    largest = study["largest_rejecting_step"]
    text = (f"observed order: {study['order_rms']:.2f} (RMS), {study['order_max']:.2f} (max)\n"
            f"largest step that still rejects: {1e3 * largest:g} ms" if largest else
            f"observed order: {study['order_rms']:.2f} (RMS), {study['order_max']:.2f} (max)\nno step rejects the disturbance")
    axis.text(0.03, 0.97, text, transform=axis.transAxes, va="top", fontsize=9,
              bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})
    axis.set(xlabel="communication step [ms]", ylabel="CoM error vs monolithic reference [mm]",
             title=f"{study['scenario']}, {study['controller']} controller, {study['coupling']}")
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=8, loc="lower right")
    png = save_figure(figure, out_dir / "sensitivity.png")
    return [csv, png]


def parse_grid(texts: list[str]) -> dict[str, list]:
    """``--grid plant.reflected_inertia=0.03,0.1,0.3`` into ``{"plant.reflected_inertia": [0.03, 0.1, 0.3]}``."""
    from cosim.errors import SystemDescriptionError
    from cosim.system.presets import parse_value

    grid, problems = {}, []
    for text in texts:
        key, sep, values = text.partition("=")
        if not sep or "." not in key or not values:
            problems.append(f"--grid {text!r}: expected instance.variable=V1,V2,...")
            continue
        grid[key.strip()] = [parse_value(v) for v in values.split(",") if v.strip()]
    if problems:
        raise SystemDescriptionError(problems)
    return grid


def parse_seeds(text: str) -> list[int]:
    """``0..99`` (inclusive) or ``1,5,9`` into a list of seeds."""
    from cosim.errors import SystemDescriptionError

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


_GRID_METRICS = ("max_body_error_mm", "rms_body_error_mm", "rms_force_error", "last_apex_phase_shift_ms",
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
        for name in _GRID_METRICS:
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
