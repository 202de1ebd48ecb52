"""The predictive law against the targets it was built for, and the step-size sweep behind them.

The targets (issue "a force controller that keeps its promises at a real sample rate") are
judged at I = 1 kg.m2, Gauss-Seidel: each at h = 1 ms, and at h = 4 ms against the thesis law
at 1 ms ("still beats it"). Where a target is missed, :func:`physical_limits` gives the numbers
of what stands in the way.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from cosim.analysis.claims import drop_is_rejected, soft_is_rejected
from cosim.analysis.comparison import trajectory_errors
from cosim.analysis.metrics import RunMetrics

__all__ = ["Target", "StepPoint", "evaluate_targets", "step_point", "largest_rejecting_step", "physical_limits"]


@dataclass
class Target:
    """One target: its bound, the values measured, and the verdicts.

    Attributes
    ----------
    name : str
        What is measured, with its unit.
    bound : str
        The target as the issue states it.
    new_1ms, new_4ms, thesis_1ms : float
        The predictive law at h = 1 ms and 4 ms, the thesis law at 1 ms.
    met_1ms : bool
        The predictive law at 1 ms is within the bound.
    beats_thesis_4ms : bool
        The predictive law at 4 ms is at least as good as the thesis law at 1 ms.
    """

    name: str
    bound: str
    new_1ms: float
    new_4ms: float
    thesis_1ms: float
    met_1ms: bool
    beats_thesis_4ms: bool


def _disturbed_apexes(metrics: RunMetrics) -> list[float]:
    """Apex heights after the disturbed hops (the second on) [m]."""
    return [h.apex_height for h in metrics.hops[1:] if math.isfinite(h.apex_height)]


def _apex_error_mm(metrics: RunMetrics, apex_height: float) -> float:
    """Largest |apex - y0| after a disturbed hop [mm]."""
    apexes = _disturbed_apexes(metrics)
    return 1e3 * max(abs(a - apex_height) for a in apexes) if apexes else float("nan")


def _peak_force(metrics: RunMetrics) -> float:
    return max(h.peak_force for h in metrics.hops) if metrics.hops else float("nan")


def _undisturbed_deviation_mm(result, passive) -> float:
    return trajectory_errors(result, passive)["max_body_error_mm"]


def _commanded_torque(result) -> float:
    return float(np.abs(result["controller.motor_torque"]).max())


def evaluate_targets(runs: dict, passive_undisturbed, nominal_peak: float, apex_height: float, torque_limit: float) -> list[Target]:
    """The targets on ``runs``: ``{"new_1ms" | "new_4ms" | "thesis_1ms": {scenario: (result, metrics)}}``."""
    def row(name: str, bound: str, measure, limit: float) -> Target:
        values = {key: measure(runs[key]) for key in ("new_1ms", "new_4ms", "thesis_1ms")}
        return Target(name, bound, values["new_1ms"], values["new_4ms"], values["thesis_1ms"],
                      values["new_1ms"] <= limit, values["new_4ms"] <= values["thesis_1ms"])

    def work(r):
        m = r["undisturbed"][1]
        return m.motor_positive_work - m.motor_negative_work

    targets = [
        row("undisturbed: max |y - y_passive| [mm]", "<= 0.1 mm",
            lambda r: _undisturbed_deviation_mm(r["undisturbed"][0], passive_undisturbed), 0.1),
        row("undisturbed: |W+| + |W-| of the motor [J]", "<= 0.01 J", work, 0.01),
    ]
    for scenario in ("drop", "soft"):
        targets += [
            row(f"{scenario}: max CoM deviation from the nominal [mm]", "<= 10 mm",
                lambda r, s=scenario: r[s][1].max_body_error_mm, 10.0),
            row(f"{scenario}: largest |apex - y0| after a disturbed hop [mm]", "<= 2 mm",
                lambda r, s=scenario: _apex_error_mm(r[s][1], apex_height), 2.0),
            row(f"{scenario}: |phase of the last apex| [ms]", "<= 2 ms",
                lambda r, s=scenario: abs(r[s][1].last_apex_phase_shift_ms), 2.0),
            row(f"{scenario}: peak toe force / F*_pk [1]", "<= 1.1",
                lambda r, s=scenario: _peak_force(r[s][1]) / nominal_peak, 1.1),
            row(f"{scenario}: largest commanded torque / limit [1]", "<= 1",
                lambda r, s=scenario: _commanded_torque(r[s][0]) / torque_limit, 1.0),
        ]
    return targets


@dataclass
class StepPoint:
    """One communication step of the step-size sweep of a force controller."""

    step_size: float
    undisturbed_deviation_mm: float
    undisturbed_motor_work: float
    drop_max_body_error_mm: float
    soft_max_body_error_mm: float
    drop_last_apex_shift_ms: float
    soft_last_apex_shift_ms: float
    drop_peak_force: float
    soft_peak_force: float
    drop_rejected: bool
    soft_rejected: bool

    def as_dict(self) -> dict:
        return asdict(self)


def step_point(step_size: float, runs: dict, passive: dict) -> StepPoint:
    """A :class:`StepPoint` from ``runs`` and the passive runs, both ``{scenario: (result, metrics)}``.

    Rejection is judged with claims 3 and 5's criteria against the passive hopper.
    """
    und_result, und = runs["undisturbed"]
    (_, drop), (soft_result, soft) = runs["drop"], runs["soft"]
    return StepPoint(
        step_size, _undisturbed_deviation_mm(und_result, passive["undisturbed"][0]),
        und.motor_positive_work - und.motor_negative_work,
        drop.max_body_error_mm, soft.max_body_error_mm, drop.last_apex_phase_shift_ms, soft.last_apex_phase_shift_ms,
        _peak_force(drop), _peak_force(soft),
        drop_is_rejected(drop, passive["drop"][1]), soft_is_rejected(soft, soft_result, passive["soft"][1]),
    )


def largest_rejecting_step(points: list[StepPoint]) -> float | None:
    """The largest step [s] below which every step of the sweep rejects both disturbances."""
    largest = None
    for point in sorted(points, key=lambda p: p.step_size):
        if not (point.drop_rejected and point.soft_rejected):
            break
        largest = point.step_size
    return largest


def physical_limits(drop_result, drop_metrics: RunMetrics, nominal, parameters, drop_depth: float = 0.05) -> dict:
    """The numbers behind a missed drop target.

    Returns
    -------
    dict
        ``search_delay_ms``: the drop hop's touchdown after the nominal one; ``fastest_search_ms``:
        the least time for the toe to close ``drop_depth`` from the nominal touchdown with the
        leg accelerated at the torque limit (body at the touchdown speed, falling, plus the leg
        from rest at rho tau_lim / J); ``leg_acceleration``: that acceleration [m/s2];
        ``leg_mass``: the rotor inertia as a mass at the toe, J / rho**2 [kg];
        ``time_at_cap_ms``: how long the plan asked for its force cap in the drop stance;
        ``force_cap``: the cap [N].
    """
    rho = parameters.output_radius / parameters.gear_ratio
    acceleration = rho * parameters.motor_torque_limit / parameters.rotor_inertia
    # drop = v t + (g + a) t^2 / 2
    a, v = nominal.gravity + acceleration, nominal.touchdown_speed
    fastest = (-v + math.sqrt(v * v + 2.0 * a * drop_depth)) / a
    delay = drop_metrics.hops[1].touchdown_lag if len(drop_metrics.hops) > 1 else float("nan")
    cap = parameters.force_cap_ratio * nominal.peak_force
    t = drop_result.time
    window = (t >= nominal.touchdown_time(2)) & (t <= nominal.touchdown_time(2) + nominal.stance_duration)
    at_cap = window & (drop_result["controller.desired_force"] >= cap * (1.0 - 1e-9))
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return {"search_delay_ms": 1e3 * delay, "fastest_search_ms": 1e3 * fastest, "leg_acceleration": acceleration,
            "leg_mass": parameters.rotor_inertia / rho**2,
            "time_at_cap_ms": 1e3 * step * int(at_cap.sum()), "force_cap": cap}
