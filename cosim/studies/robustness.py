"""Robustness studies: controllers judged on robots that differ from their model and on sensors
that are not perfect.

An uncertainty *box* gives a range to each varied start value (plant parameters, sensor errors,
anything ``--set`` reaches). The study runs every controller and scenario asked for at the box's
corners (every combination of the ends; a range of one value is one end) and at seeded Monte
Carlo samples: a Latin hypercube by default (each range cut into as many strata as samples,
one sample per stratum and range, scipy's ``qmc.LatinHypercube``), or plain uniform draws.
The controllers keep their nominal model: only the start values of the box change.

Each run is judged against the gait the controller is meant to keep, the passive hopper of its
nominal model (what the robot's designers asked for, whatever the robot turned out to be):

- ``physically_valid``: never a bottomed spring, an actuator out of its travel or the body
  below the ground (:mod:`cosim.analysis.physical`);
- ``fallen``: the body went below the ground, or the hopping stopped (no apex in the last two
  nominal periods of the run);
- ``survived``: valid and not fallen;
- the largest CoM deviation from the nominal hopper [mm]; from the 5th hop on (the steady
  state, when the run has one): the largest apex height error from the nominal apex y0 [mm],
  the mean hop period and its largest error from the nominal period [ms]; the motor's positive
  and negative work [J] and the time in torque saturation [s].
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from cosim.analysis.metrics import compute_metrics
from cosim.analysis.physical import CHECK_NAMES, invalid_durations
from cosim.errors import CosimError, SystemDescriptionError
from cosim.hopper.model import nominal_from_start_values
from cosim.studies.tasks import CosimOutcome, CosimTask, controller_label, failure_text, run_task

__all__ = ["parse_vary", "corner_cases", "sample_cases", "study_cases", "judge", "run_robustness_task", "robustness_study", "summarize",
           "write_robustness", "SAMPLINGS", "STEADY_FROM_HOP"]

SAMPLINGS = ("lhs", "uniform")
STEADY_FROM_HOP = 5  # the steady-state metrics use the hops from this one on
_FALLEN_AFTER_PERIODS = 2.0  # no apex in this many nominal periods at the end: the hopping stopped
PERCENTILES = (50, 90, 99)
TERRAIN_SEED = "ground.terrain_seed"


def parse_vary(texts: list[str]) -> dict[str, tuple[float, float]]:
    """``INST.VAR=LO:HI`` (or ``INST.VAR=V``, a range of one value) as ``{name: (lo, hi)}``.

    Raises
    ------
    SystemDescriptionError
        Listing every malformed entry, inverted range, non-finite end and name given twice.
    """
    ranges, problems = {}, []
    for text in texts:
        name, equals, value = text.partition("=")
        name = name.strip()
        if not equals or "." not in name or not value.strip():
            problems.append(f"--vary {text}: expected INST.VAR=LO:HI (or INST.VAR=VALUE)")
            continue
        ends = value.split(":")
        try:
            low, high = (float(ends[0]), float(ends[-1])) if len(ends) <= 2 else (None, None)
        except ValueError:
            problems.append(f"--vary {text}: {value!r} is not LO:HI with two numbers")
            continue
        if low is None:
            problems.append(f"--vary {text}: {value!r} has more than two ends; expected LO:HI")
        elif not (math.isfinite(low) and math.isfinite(high)):
            problems.append(f"--vary {text}: the ends must be finite numbers")
        elif low > high:
            problems.append(f"--vary {text}: the range is inverted ({low:g} > {high:g}); give it as {high:g}:{low:g}")
        elif name in ranges:
            problems.append(f"--vary {text}: {name} is varied twice")
        else:
            ranges[name] = (low, high)
    if problems:
        raise SystemDescriptionError(problems)
    return ranges


def corner_cases(box: dict[str, tuple[float, float]]) -> list[dict[str, float]]:
    """Every combination of the ranges' ends (a range of one value contributes it once)."""
    ends = [sorted({low, high}) for low, high in box.values()]
    return [dict(zip(box, values)) for values in itertools.product(*ends)]


def sample_cases(box: dict[str, tuple[float, float]], count: int, sampling: str = "lhs", seed: int = 0) -> list[dict[str, float]]:
    """``count`` seeded Monte Carlo samples of ``box``: a Latin hypercube (``lhs``) or uniform draws."""
    if not box or count <= 0:
        return []
    if sampling == "lhs":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(box), seed=seed).random(count)
    elif sampling == "uniform":
        unit = np.random.default_rng(seed).random((count, len(box)))
    else:
        raise SystemDescriptionError(f"--sampling {sampling!r}: expected one of {', '.join(SAMPLINGS)}")
    lows = np.array([low for low, _ in box.values()])
    highs = np.array([high for _, high in box.values()])
    values = lows + unit * (highs - lows)
    return [{name: float(v) for name, v in zip(box, row)} for row in values]


def _nominal_of(system):
    """The nominal hopper of the controller's model (its start values), else of the defaults."""
    controller = next((c for c in system.components if c.name == "controller"), None)
    return nominal_from_start_values(dict(controller.start) if controller is not None else {})


def judge(result, nominal, torque_limit: float) -> dict:
    """The judgement of one run (see the module) as a flat dict of numbers and flags."""
    metrics = compute_metrics(result, nominal, torque_limit)
    invalid = invalid_durations(result)
    valid = all(invalid[name] == 0 for name in CHECK_NAMES)
    hops = metrics.hops
    apexes = [h.apex_time for h in hops if math.isfinite(h.apex_time)]
    stop = float(result.time[-1])
    stopped = not apexes or apexes[-1] < stop - _FALLEN_AFTER_PERIODS * nominal.period
    fallen = bool(invalid["body_below_ground"] > 0 or stopped)
    steady = [h for h in hops[STEADY_FROM_HOP - 1:] if math.isfinite(h.apex_time)]
    apex_error = max((abs(h.apex_height - nominal.initial_body_height) for h in steady), default=math.nan)
    periods = np.diff([h.apex_time for h in steady])
    return {
        "survived": int(valid and not fallen), "physically_valid": int(valid), "fallen": int(fallen),
        **{f"{name}_s": invalid[name] for name in CHECK_NAMES},
        "max_com_deviation_mm": metrics.max_body_error_mm,
        "apex_error_mm": 1e3 * apex_error,
        "mean_period_ms": 1e3 * float(np.mean(periods)) if len(periods) else math.nan,
        "period_error_ms": 1e3 * float(np.max(np.abs(periods - nominal.period))) if len(periods) else math.nan,
        "motor_positive_work_J": metrics.motor_positive_work, "motor_negative_work_J": metrics.motor_negative_work,
        "time_in_saturation_s": metrics.time_in_saturation, "hops": len(hops),
    }


def run_robustness_task(task: CosimTask, fmu_folder: Path | None) -> CosimOutcome:
    """Run one case of the study and judge it (on any worker)."""
    try:
        system, result, wall = run_task(task, fmu_folder)
        plant = next(c for c in system.components if c.name == "plant")
        verdict = judge(result, _nominal_of(system), float(plant.start.get("motor_torque_limit", 25.0)))
    except (CosimError, ValueError) as error:
        return CosimOutcome(task, error=failure_text(error))
    return CosimOutcome(task, verdict, wall)


def study_cases(box: dict[str, tuple[float, float]], *, corners: bool = True, samples: int = 0, sampling: str = "lhs",
                seed: int = 0, terrain_seeds: list[int] | None = None) -> list[tuple[str, int, dict]]:
    """The cases of a study, (kind, index, start values): the box's corners and its samples; with
    ``terrain_seeds``, each case on one random terrain: sample i on seed i (then there must be as
    many samples as seeds and no corners), or, with no box, one case per seed.

    Raises
    ------
    SystemDescriptionError
        When the seeds cannot be paired with the cases.
    """
    cases = ([("corner", i, values) for i, values in enumerate(corner_cases(box))] if corners and box else [])
    cases += [("sample", i, values) for i, values in enumerate(sample_cases(box, samples, sampling, seed))]
    if terrain_seeds is None:
        return cases
    if not box:
        return [("seed", i, {TERRAIN_SEED: terrain}) for i, terrain in enumerate(terrain_seeds)]
    if corners or samples != len(terrain_seeds):
        raise SystemDescriptionError(f"--terrain-seeds with --vary pairs sample i with seed i: give --no-corners and --samples "
                                     f"{len(terrain_seeds)} (one sample per seed), not {'the corners and ' if corners else ''}"
                                     f"{samples} sample(s)")
    return [(kind, index, {**values, TERRAIN_SEED: terrain}) for (kind, index, values), terrain in zip(cases, terrain_seeds)]


def robustness_study(controllers: list[str], scenarios: list[str], box: dict[str, tuple[float, float]], executor, *,
                     corners: bool = True, samples: int = 0, sampling: str = "lhs", seed: int = 0, step_size: float = 1e-3,
                     coupling: str = "gauss-seidel", assignments: tuple[str, ...] = (), stop_time: float | None = None,
                     sensors: bool = False, fmus: tuple[tuple[str, str], ...] = (), terrain_seeds: list[int] | None = None,
                     system: str | None = None, label: str | None = None) -> dict:
    """Every controller and scenario at every case of the box (:func:`study_cases`); returns
    ``rows`` (one per run, in task order) and what was asked. With ``fmus`` swapped in, the rows
    and the summary name the controller by :func:`~cosim.studies.tasks.controller_label`, or by
    ``label`` where given. ``system`` (:attr:`CosimTask.system`) runs a hopper SSP of the user's
    in place of the shipped system."""
    labels = {controller: label or controller_label(controller, fmus) for controller in controllers}
    cases = study_cases(box, corners=corners, samples=samples, sampling=sampling, seed=seed, terrain_seeds=terrain_seeds)
    tasks = [CosimTask(scenario, controller, step_size, coupling,
                       tuple(assignments) + tuple(f"{name}={value!r}" for name, value in values.items()), stop_time, False,
                       (kind, index, tuple(values.items())), sensors, fmus, system=system)
             for controller in controllers for scenario in scenarios for kind, index, values in cases]
    rows = []
    for outcome in executor.map(run_robustness_task, tasks):
        task = outcome.task
        kind, index, values = task.label
        row = {"controller": labels[task.controller], "scenario": task.scenario, "case": kind, "index": index,
               **dict(values)}
        row.update(outcome.metrics if not outcome.error else {"survived": 0})
        row["wall_time_s"] = outcome.wall_time
        row["error"] = outcome.error or ""
        rows.append(row)
    return {"rows": rows, "box": box, "controllers": [labels[c] for c in controllers], "scenarios": scenarios, "samples": samples,
            "sampling": sampling, "seed": seed, "corners": corners, "step_size": step_size, "coupling": coupling,
            "terrain_seeds": terrain_seeds}


def summarize(study: dict, worst: int = 3) -> list[dict]:
    """Per controller and scenario: runs, survivors, the survival rate, percentiles of the CoM
    deviation, the largest steady apex and period errors, and the ``worst`` runs (largest CoM
    deviation, non-survivors first) with their parameters."""
    summary = []
    for controller in study["controllers"]:
        for scenario in study["scenarios"]:
            rows = [r for r in study["rows"] if r["controller"] == controller and r["scenario"] == scenario]
            deviations = np.array([r.get("max_com_deviation_mm", math.nan) for r in rows], dtype=float)
            finite = deviations[np.isfinite(deviations)]
            ranked = sorted(rows, key=_badness)
            summary.append({
                "controller": controller, "scenario": scenario, "runs": len(rows),
                "survived": sum(r["survived"] for r in rows), "failed": sum(1 for r in rows if r["error"]),
                "survival_rate": sum(r["survived"] for r in rows) / len(rows) if rows else math.nan,
                **{f"deviation_p{p}_mm": float(np.percentile(finite, p)) if len(finite) else math.nan for p in PERCENTILES},
                "deviation_max_mm": float(finite.max()) if len(finite) else math.nan,
                "apex_error_max_mm": _largest(rows, "apex_error_mm"), "period_error_max_ms": _largest(rows, "period_error_ms"),
                "worst": [{"case": f"{r['case']} {r['index']}", **{k: r[k] for k in _case_keys(study)},
                           "max_com_deviation_mm": r.get("max_com_deviation_mm", math.nan), "survived": r["survived"],
                           "why": _why(r)} for r in ranked[:worst]],
            })
    return summary


def _case_keys(study: dict) -> list[str]:
    """The start values that tell the cases apart: the box's, and the terrain seed when there is one."""
    return list(study["box"]) + ([TERRAIN_SEED] if study.get("terrain_seeds") else [])


def _badness(row: dict) -> tuple:
    """Sort key: runs that did not survive first, then the largest CoM deviation (a failed run's, unknown, first)."""
    deviation = row.get("max_com_deviation_mm", math.nan)
    return row["survived"], -(deviation if math.isfinite(deviation) else math.inf)


def _largest(rows: list[dict], key: str) -> float:
    values = [r[key] for r in rows if math.isfinite(r.get(key, math.nan))]
    return max(values) if values else math.nan


def _why(row: dict) -> str:
    if row["error"]:
        return f"failed: {row['error']}"
    causes = [name.replace("_", " ") for name in CHECK_NAMES if row.get(f"{name}_s", 0) > 0]
    if row.get("fallen") and "body below ground" not in causes:
        causes.append("hopping stopped")
    return ", ".join(causes) or "survived"


def format_summary(study: dict, summary: list[dict]) -> list[str]:
    """The summary as lines for the terminal and ``summary.md``."""
    lines = [f"| controller | scenario | runs | survived | survival | CoM deviation p50 / p90 / max [mm] | "
             f"apex error from hop {STEADY_FROM_HOP} [mm] | period error from hop {STEADY_FROM_HOP} [ms] |",
             "|---|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(f"| {s['controller']} | {s['scenario']} | {s['runs']} | {s['survived']} | {100 * s['survival_rate']:.1f} % | "
                     f"{s['deviation_p50_mm']:.3g} / {s['deviation_p90_mm']:.3g} / {s['deviation_max_mm']:.3g} | "
                     f"{s['apex_error_max_mm']:.3g} | {s['period_error_max_ms']:.3g} |")
    lines.append("")
    for s in summary:
        lines.append(f"worst runs, {s['controller']}, {s['scenario']}:")
        for w in s["worst"]:
            settings = ", ".join(f"{k}={w[k]:.6g}" for k in _case_keys(study))
            lines.append(f"  {w['case']}: {settings + ': ' if settings else ''}{w['max_com_deviation_mm']:.4g} mm, {w['why']}")
    return lines


def write_robustness(study: dict, summary: list[dict], out_dir: Path) -> list[Path]:
    """``robustness.csv`` (one row per run), ``summary.md``, ``survival.png`` and ``deviation.png`` into ``out_dir``."""
    import csv as csv_module
    import io

    from cosim.files import save_figure
    from toolchain.atomic import write_atomically

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = study["rows"]
    names = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv_module.DictWriter(buffer, fieldnames=names, lineterminator="\n", restval="")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    table = write_atomically(out_dir / "robustness.csv", buffer.getvalue())
    box = ", ".join(f"{k} in [{low:g}, {high:g}]" for k, (low, high) in study["box"].items())
    header = [f"# Robustness: {', '.join(study['controllers'])}; {', '.join(study['scenarios'])}", "",
              f"Box: {box}. Cases: {'the corners and ' if study['corners'] else ''}{study['samples']} samples "
              f"({study['sampling']}, seed {study['seed']}). Step {study['step_size']:g} s, {study['coupling']}.", ""]
    report = write_atomically(out_dir / "summary.md", "\n".join(header + format_summary(study, summary)) + "\n")
    return [table, report, save_figure(_survival_figure(study), out_dir / "survival.png"),
            save_figure(_deviation_figure(study), out_dir / "deviation.png")]


def _groups(study: dict):
    for controller in study["controllers"]:
        for scenario in study["scenarios"]:
            yield f"{controller}, {scenario}", [r for r in study["rows"] if r["controller"] == controller and r["scenario"] == scenario]


def _survival_figure(study: dict):
    """Survival rate against each varied value (runs binned over its range), one line per
    controller and scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(study["box"])
    figure, axes = plt.subplots(1, max(1, len(keys)), figsize=(3.6 * max(1, len(keys)), 3.6), squeeze=False)
    for axis, key in zip(axes[0], keys or [None]):
        if key is None:
            axis.set_axis_off()
            continue
        low, high = study["box"][key]
        edges = np.linspace(low, high, 7) if high > low else np.array([low - 0.5, low + 0.5])
        for label, rows in _groups(study):
            values = np.array([r[key] for r in rows])
            survived = np.array([r["survived"] for r in rows])
            where = np.clip(np.digitize(values, edges[1:-1]), 0, len(edges) - 2)
            rates = [survived[where == b].mean() if np.any(where == b) else np.nan for b in range(len(edges) - 1)]
            axis.plot(0.5 * (edges[1:] + edges[:-1]), 100 * np.array(rates), marker="o", label=label)
        axis.set(xlabel=key, ylabel="survived [%]", ylim=(-5, 105))
        axis.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        axis.grid(alpha=0.3)
    if keys:
        axes[0][0].legend(fontsize=7)
    figure.suptitle("Survival (physically valid, not fallen) across the box", fontsize=10)
    figure.tight_layout()
    return figure


def _deviation_figure(study: dict):
    """The distribution of the largest CoM deviation per controller and scenario; survivors
    in blue, the others in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(_groups(study))
    figure, axis = plt.subplots(figsize=(max(6.5, 1.6 * len(groups)), 4.6))
    rng = np.random.default_rng(0)  # the points' horizontal jitter only
    for position, (_label, rows) in enumerate(groups):
        values = np.array([r.get("max_com_deviation_mm", math.nan) for r in rows], dtype=float)
        good = np.isfinite(values) & (values > 0)
        if good.any():
            axis.boxplot(values[good], positions=[position], widths=0.5, showfliers=False)
        survived = np.array([r["survived"] for r in rows], dtype=bool)
        jitter = position + rng.uniform(-0.18, 0.18, len(values))
        axis.scatter(jitter[good & survived], values[good & survived], s=8, color="tab:blue", alpha=0.6)
        axis.scatter(jitter[good & ~survived], values[good & ~survived], s=10, color="red", marker="x")
    axis.set_xticks(range(len(groups)), [label for label, _ in groups], rotation=20, fontsize=8)
    if any(np.isfinite(r.get("max_com_deviation_mm", math.nan)) and r.get("max_com_deviation_mm", 0) > 0
           for _, rows in groups for r in rows):
        axis.set_yscale("log")  # (not when every run failed: there is nothing to draw)
    axis.set_ylabel("largest CoM deviation from the nominal hopper [mm]")
    axis.set_title("CoM deviation across the box\nblue dots: survived, red crosses: did not", fontsize=10)
    axis.grid(alpha=0.3, which="both")
    figure.tight_layout()
    return figure
