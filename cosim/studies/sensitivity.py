"""Step-size sensitivity: one scenario through the FMUs at each communication step, against the
monolithic reference (run once for a continuous law, at each step for the sampled predictive law).

It measures what the step does to the answer: CoM, toe-force, peak-force and event-time errors,
motor work, wall time, the observed order of convergence (least-squares slope of log error
against log step), and the largest step at which the disturbance is still rejected by the
reproduction report's criteria (claims 3 and 5).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cosim.analysis.cases import SAMPLED, reference_case
from cosim.analysis.claims import drop_is_rejected, soft_is_rejected
from cosim.analysis.comparison import event_errors, trajectory_errors
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.reference import ReferenceOptions, simulate_reference
from cosim.files import save_figure, write_csv_atomically
from cosim.result import SimulationResult
from cosim.studies.tasks import CosimTask, run_cosim_task

__all__ = ["sensitivity_study", "write_sensitivity", "observed_order", "order_caveat", "format_order"]


def observed_order(steps: list[float], errors: list[float]) -> float:
    """Least-squares slope of log(error) against log(step): the observed order of convergence."""
    pairs = [(math.log(h), math.log(e)) for h, e in zip(steps, errors) if e > 0 and math.isfinite(e)]
    if len(pairs) < 2:
        return float("nan")
    x, y = np.array(pairs).T
    return float(np.polyfit(x, y, 1)[0])


def order_caveat(steps: list[float], *errors: list[float]) -> str | None:
    """Why an observed order cannot be read from these runs, or None when it can: three or more
    steps, and errors that fall as the step shrinks."""
    if len(steps) < 3:
        return f"{len(steps)} step size{'s' if len(steps) != 1 else ''}; a slope needs at least three"
    for series in errors:
        if observed_order(steps, series) <= 0:
            return "the errors do not fall as the step shrinks"
    return None


def format_order(study: dict, rms: str = "RMS", maximum: str = "max") -> str:
    """The observed order as a sentence, or why it cannot be estimated."""
    if study.get("order_caveat"):
        return f"cannot be estimated from these runs ({study['order_caveat']})"
    return f"{study['order_rms']:.2f} ({rms}), {study['order_max']:.2f} ({maximum})"


def _result_of(trajectory: dict) -> SimulationResult:
    return SimulationResult(trajectory["time"], {k: v for k, v in trajectory.items() if k != "time"})


def sensitivity_study(scenario: str, controller: str, step_sizes: list[float], executor, coupling: str = "gauss-seidel",
                      assignments: tuple[str, ...] = (), sensors: bool = False, fmi_version: str = "2") -> dict:
    """Co-simulate ``scenario`` at every step and compare with the reference (``fmi_version``:
    of our Python FMUs).

    Returns
    -------
    dict
        ``rows`` (one dict per step, ascending step), ``order_rms`` and ``order_max`` (observed
        orders), ``largest_rejecting_step`` (None if no step rejects) and ``criterion``.
    """
    from cosim.system.controllers import CONTROLLERS

    steps = sorted(set(float(h) for h in step_sizes))
    reference_assignments = [a for a in assignments if not a.startswith("ground.scenario")]
    kind = CONTROLLERS[controller].reference if controller in CONTROLLERS else "force"
    case = reference_case(scenario, kind, reference_assignments if kind != "passive" else
                          [a for a in reference_assignments if not a.startswith("controller.")])
    stop = 3.0 * case.nominal.period
    # A continuous law has one reference, the limit of small steps; a sampled law (the
    # predictive and adaptive ones) is sampled and held in its reference too, at each step: its errors are
    # then the co-simulation chain's alone, and no order of convergence is observed.
    sampled = kind in SAMPLED
    references = {}
    for h in steps if sampled else (None,):
        options = ReferenceOptions(controller_period=h) if sampled else ReferenceOptions()
        result = simulate_reference(case.plant, case.schedule, case.controller, stop, options)
        references[h] = (result, compute_metrics(result, case.nominal, case.plant.motor_torque_limit))
    passive_case = reference_case(scenario, "passive", [a for a in reference_assignments if not a.startswith("controller.")])
    passive = compute_metrics(simulate_reference(passive_case.plant, passive_case.schedule, None, stop), passive_case.nominal)
    tasks = [CosimTask(scenario, controller, h, coupling, tuple(assignments), None, True, (), sensors, fmi_version=fmi_version)
             for h in steps]
    outcomes = executor.map(run_cosim_task, tasks)
    amplitude = case.nominal.initial_body_height - case.nominal.minimum_body_height
    rows = []
    for h, outcome in zip(steps, outcomes):
        if outcome.error:
            rows.append({"step_size": h, "error": outcome.error})
            continue
        run = _result_of(outcome.trajectory)
        reference, reference_metrics = references[h if sampled else None]
        errors = trajectory_errors(run, reference)
        metrics = compute_metrics(run, case.nominal, case.plant.motor_torque_limit)
        events = event_errors(metrics, reference_metrics)
        if scenario == "drop":
            rejected = drop_is_rejected(metrics, passive)
        elif scenario == "soft":
            rejected = soft_is_rejected(metrics, run, passive)
        else:  # undisturbed: claim 1, the controlled hopper stays the passive one
            rejected = bool(errors["max_body_error_mm"] < 1e3 * 0.01 * amplitude)
        rows.append({
            "step_size": h,
            **errors,
            "peak_force_error_N": events["max_peak_force_error_N"],
            "touchdown_time_error_ms": events["max_touchdown_time_error_ms"],
            "liftoff_time_error_ms": events["max_liftoff_time_error_ms"],
            "hop_count_difference": events["hop_count"][0] - events["hop_count"][1],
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
        "order_rms": float("nan") if sampled else observed_order([r["step_size"] for r in good], [r["rms_body_error_mm"] for r in good]),
        "order_max": float("nan") if sampled else observed_order([r["step_size"] for r in good], [r["max_body_error_mm"] for r in good]),
        "order_caveat": None if sampled else order_caveat([r["step_size"] for r in good], [r["rms_body_error_mm"] for r in good],
                                                          [r["max_body_error_mm"] for r in good]),
        "sampled_reference": sampled,
        "largest_rejecting_step": max(rejecting) if rejecting else None,
        "criterion": {"drop": "claim 3 of the report", "soft": "claim 5 of the report",
                      "undisturbed": "claim 1: within 1 % of the hop amplitude of the passive hopper"}.get(scenario, ""),
    }


def write_sensitivity(study: dict, out_dir: Path) -> list[Path]:
    """``sensitivity.csv`` and ``sensitivity.png`` into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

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
    order = ("reference sampled at each step: errors of the chain alone" if study.get("sampled_reference") else
             f"observed order: {format_order(study)}")
    text = (f"{order}\nlargest step that still rejects: {1e3 * largest:g} ms" if largest else
            f"{order}\nno step rejects the disturbance")
    axis.text(0.03, 0.97, text, transform=axis.transAxes, va="top", fontsize=9,
              bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})
    axis.set(xlabel="communication step h [ms]", ylabel="CoM error vs monolithic reference [mm]")
    axis.set_title(f"Step-size sweep: {study['scenario']} scenario, {study['controller']} controller, {study['coupling']}",
                   fontsize=10)
    # Ticks at the swept steps, none between them (minor labels of a log axis crowd each other),
    # in plain numbers (a log axis would say 2 x 10^0).
    steps = sorted({1e3 * r["step_size"] for r in good})
    axis.set_xticks(steps, [f"{v:g}" for v in steps])
    axis.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    axis.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.yaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=8, loc="lower right")
    png = save_figure(figure, out_dir / "sensitivity.png")
    return [csv, png]
