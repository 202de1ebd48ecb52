"""A step-size study of any system: the system itself at a finer step is its reference.

Our hopper has a monolithic reference; a system of other FMUs (an SSP from another tool, a TOML
system of one's own, our hopper with someone else's controller) has none. The study then runs
the system at every step asked and once more at the reference step, by default a sixteenth of
the finest. For each judged output it reports the largest and the RMS difference from that run,
on each run's own grid (the reference is interpolated linearly where its grid has no sample),
and the observed order: the least-squares slope of log error against log step.

The reference carries an error of its own, C h_ref^p. Against it, the error of step h reads
C (h^p - h_ref^p). With h_ref = h_min / 16 that is at most 1/16 of the finest step's error in
first order, which lifts the slope fitted from 4, 2 and 1 times h_min by 0.035; in second order
the bias is below 0.002.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.errors import SystemDescriptionError
from cosim.files import save_figure, write_csv_atomically
from cosim.studies.sensitivity import observed_order, order_caveat
from cosim.studies.system_runs import SystemTask, run_system_task, shippable
from cosim.system.spec import SystemSpec

__all__ = ["REFERENCE_DIVISOR", "HOPPER_OUTPUTS", "default_outputs", "system_step_study", "write_system_steps", "format_orders"]

REFERENCE_DIVISOR = 16
# What the hopper's own studies judge: the CoM and the toe force.
HOPPER_OUTPUTS = ("plant.body_height", "plant.spring_force")


def default_outputs(available: list[str]) -> tuple[list[str], str]:
    """The outputs a study judges when none are named, and why those: the hopper's CoM and toe
    force where the system has them, else every Real output."""
    if all(name in available for name in HOPPER_OUTPUTS):
        return list(HOPPER_OUTPUTS), "the hopper's CoM and toe force"
    return list(available), "every Real output"


def _errors(outcome, reference, outputs: list[str]) -> dict[str, float]:
    """``OUTPUT:max_error`` and ``OUTPUT:rms_error`` of one run against the reference run, on
    the run's grid after its first sample (the start is the same in every run)."""
    row = {}
    times = outcome.time[1:]
    for name in outputs:
        difference = outcome.values[name][1:] - np.interp(times, reference.time, reference.values[name])
        row[f"{name}:max_error"] = float(np.max(np.abs(difference))) if difference.size else 0.0
        row[f"{name}:rms_error"] = float(np.sqrt(np.mean(difference**2))) if difference.size else 0.0
    return row


def system_step_study(system: SystemSpec, step_sizes: list[float], executor, outputs: list[str],
                      reference_step: float | None = None, name: str | None = None) -> dict:
    """Run ``system`` at every step and at ``reference_step`` and judge ``outputs``.

    Parameters
    ----------
    system : SystemSpec
        The system with its start values and stop time; its step is replaced by each of ``step_sizes``.
    step_sizes : list of float
        The communication steps [s]; two or more.
    executor : SweepExecutor
        Runs the tasks; its bundle must hold the files :func:`shippable` names.
    outputs : list of str
        The judged outputs, ``inst.var`` (Real outputs of the system).
    reference_step : float, optional
        The reference run's step [s]; default the finest step divided by :data:`REFERENCE_DIVISOR`.
    name : str, optional
        What the table and figure call the system (default: its file).

    Returns
    -------
    dict
        ``rows`` (one per step, ascending, with ``step_size``, each output's errors,
        ``wall_time_s`` and ``error``), ``orders`` (per output: ``order_max``, ``order_rms`` and
        ``caveat``), ``reference_step``, ``outputs`` and ``reference_error`` (None, or why the
        reference run failed).
    """
    steps = sorted({float(h) for h in step_sizes})
    if len(steps) < 2:
        raise SystemDescriptionError(f"--step-sizes: a step-size study needs at least two steps, got {len(steps)}")
    reference_step = float(reference_step) if reference_step is not None else steps[0] / REFERENCE_DIVISOR
    if reference_step >= steps[0]:
        raise SystemDescriptionError(f"the reference step {reference_step:g} s must be finer than the finest step {steps[0]:g} s")
    shipped, _ = shippable(system)
    tasks = [SystemTask(shipped, h, (), tuple(outputs), ("step", h)) for h in [reference_step, *steps]]
    reference, *outcomes = executor.map(run_system_task, tasks)
    rows = []
    for h, outcome in zip(steps, outcomes):
        row = {"step_size": h, "wall_time_s": outcome.wall_time, "error": outcome.error or ""}
        if outcome.error is None and reference.error is None:
            row.update(_errors(outcome, reference, outputs))
        rows.append(row)
    good = [r for r in rows if not r["error"] and reference.error is None]
    orders = {}
    for output in outputs:
        good_steps = [r["step_size"] for r in good]
        largest, rms = [r[f"{output}:max_error"] for r in good], [r[f"{output}:rms_error"] for r in good]
        orders[output] = {"order_max": observed_order(good_steps, largest), "order_rms": observed_order(good_steps, rms),
                        "caveat": order_caveat(good_steps, largest, rms)}
    return {"rows": rows, "orders": orders, "outputs": list(outputs), "reference_step": reference_step,
            "reference_error": reference.error, "coupling": system.experiment.coupling, "name": name or Path(system.source).name}


def format_orders(study: dict) -> list[str]:
    """One line per judged output: its observed order, or why none can be read."""
    lines = []
    for name, order in study["orders"].items():
        if order["caveat"]:
            lines.append(f"{name}: observed order cannot be estimated ({order['caveat']})")
        else:
            lines.append(f"{name}: observed order {order['order_max']:.2f} (max), {order['order_rms']:.2f} (RMS)")
    return lines


def write_system_steps(study: dict, out_dir: Path) -> list[Path]:
    """``sensitivity.csv`` (per step, each output's errors), ``orders.csv`` (per output) and
    ``sensitivity.png`` (log-log error against step) into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, outputs = study["rows"], study["outputs"]
    names = ["step_size", *[f"{o}:{kind}_error" for o in outputs for kind in ("max", "rms")], "wall_time_s"]
    columns = [np.array([float(r.get(n, float("nan"))) for r in rows]) for n in names]
    table = write_csv_atomically(out_dir / "sensitivity.csv", names, columns)
    orders = write_csv_atomically(out_dir / "orders.csv", ["output", "order_max", "order_rms", "caveat"],
                                  [np.array(outputs, dtype=object),
                                   *[np.array([study["orders"][o][n] for o in outputs]) for n in ("order_max", "order_rms")],
                                   np.array([study["orders"][o]["caveat"] or "" for o in outputs], dtype=object)])
    figure, axis = plt.subplots(figsize=(7, 5))
    good = [r for r in rows if not r["error"] and f"{outputs[0]}:max_error" in r] if outputs else []
    h = np.array([r["step_size"] for r in good])
    for name in outputs:
        order = study["orders"][name]
        label = f"{name} (order {order['order_max']:.2f})" if not order["caveat"] else f"{name} (no order)"
        errors = np.array([r[f"{name}:max_error"] for r in good])
        shown = errors > 0
        axis.loglog(h[shown], errors[shown], marker="o", label=label)
    axis.set(xlabel="communication step h [s]", ylabel=f"max |y - y_ref| (reference: h = {study['reference_step']:g} s)")
    axis.set_title(f"Step-size study: {study['name']}, {study['coupling']}", fontsize=10)
    axis.grid(alpha=0.3, which="both")
    if outputs:
        axis.legend(fontsize=8, loc="lower right")
    png = save_figure(figure, out_dir / "sensitivity.png")
    return [table, orders, png]
