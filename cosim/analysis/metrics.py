"""Metrics of a run against the nominal passive hopper (docs/physics.md section 6).

Works on any :class:`~cosim.result.SimulationResult` with ``plant.*`` columns, from the
reference or from a co-simulation. Event times come from the result's events where it has
them (exact), else from the samples. Integrals are time-weighted (trapezoid), so unevenly
spaced rows (event instants added to a grid) weigh what they should.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from controller import NominalHopper
from cosim.result import SimulationResult

__all__ = ["HopMetrics", "RunMetrics", "compute_metrics", "OVERSHOOT_WINDOW"]

OVERSHOOT_WINDOW = 0.020  # [s] after an actual touchdown, docs/physics.md section 6


@dataclass
class HopMetrics:
    """One stance phase and the apex after it.

    Attributes
    ----------
    hop : int
        1-based.
    touchdown_time, liftoff_time : float
        [s]; liftoff is NaN when the run stops in stance.
    stance_duration : float
        [s].
    peak_force : float
        [N].
    force_overshoot : float
        Largest F - F_d within ``OVERSHOOT_WINDOW`` after touchdown [N].
    apex_time, apex_height : float
        The apex after this hop [s], [m]; NaN if the run stops first.
    apex_lag : float
        apex_time - hop * T [s].
    touchdown_lag : float
        touchdown_time - nominal touchdown of the hop [s].
    """

    hop: int
    touchdown_time: float
    liftoff_time: float
    stance_duration: float
    peak_force: float
    force_overshoot: float
    apex_time: float
    apex_height: float
    apex_lag: float
    touchdown_lag: float


@dataclass
class RunMetrics:
    """Whole-run metrics; lengths in mm where the name says so, else SI."""

    hops: list[HopMetrics] = field(default_factory=list)
    last_apex_phase_shift_ms: float = float("nan")
    max_body_error_mm: float = float("nan")
    rms_body_error_mm: float = float("nan")
    rms_force_error: float = float("nan")
    motor_positive_work: float = 0.0
    motor_negative_work: float = 0.0
    peak_motor_torque: float = 0.0
    time_in_saturation: float = 0.0
    peak_spring_energy: float = 0.0
    spring_work: float = 0.0
    spring_work_share: float = float("nan")

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return asdict(self)


def _integral(time: np.ndarray, values: np.ndarray) -> float:
    return float(np.trapezoid(values, time)) if len(time) > 1 else 0.0


def _event_times(result: SimulationResult, kind: str) -> list[float]:
    if result.events:
        return sorted(result.event_times(kind))
    counter, stamp = f"plant.{kind}_count", f"plant.last_{kind}_time"
    if counter in result.columns and stamp in result.columns:
        # Co-simulation results: the plant FMU counts events and stamps them exactly.
        counts, stamps = result[counter], result[stamp]
        rises = np.flatnonzero(np.diff(counts) > 0) + 1
        return [float(stamps[i]) for i in rises]
    # Fallback for results without events: in_contact transitions between samples.
    contact = result["plant.in_contact"] > 0.5
    change = np.flatnonzero(contact[1:] != contact[:-1]) + 1
    if kind == "touchdown":
        return [float(result.time[i]) for i in change if contact[i]]
    if kind == "liftoff":
        return [float(result.time[i]) for i in change if not contact[i]]
    velocity = result["plant.body_velocity"]
    crossing = np.flatnonzero((velocity[:-1] > 0.0) & (velocity[1:] <= 0.0) & ~contact[1:]) + 1
    return [float(result.time[i]) for i in crossing]


def _apex_height(result: SimulationResult, apex: float) -> float:
    """Body height at an apex: the plant's exact stamp where it reports one, else interpolated."""
    if not np.isfinite(apex):
        return float("nan")
    if "plant.last_apex_time" in result.columns and "plant.last_apex_height" in result.columns:
        rows = np.flatnonzero(result["plant.last_apex_time"] == apex)
        if len(rows):
            return float(result["plant.last_apex_height"][rows[0]])
    return float(np.interp(apex, result.time, result["plant.body_height"]))


def _peak_force(result: SimulationResult, t: np.ndarray, force: np.ndarray, touchdown: float, end: float,
                in_stance: np.ndarray) -> float:
    """Peak toe force of one stance: the plant's exact per-stance peak where it reports one
    (co-simulation samples may straddle the crest), else the largest sample."""
    sampled = float(force[in_stance].max()) if in_stance.any() else 0.0
    if "plant.stance_peak_force" not in result.columns:
        return sampled
    first = int(np.searchsorted(t, touchdown, side="left"))
    last = min(int(np.searchsorted(t, end, side="right")), len(t) - 1)  # one sample past liftoff
    return max(sampled, float(result["plant.stance_peak_force"][first:last + 1].max()))


def compute_metrics(
    result: SimulationResult, nominal: NominalHopper, motor_torque_limit: float | None = None
) -> RunMetrics:
    """Metrics of ``result`` against ``nominal``.

    Parameters
    ----------
    result : SimulationResult
        Needs ``plant.body_height``, ``plant.body_velocity``, ``plant.spring_force``,
        ``plant.in_contact``, ``plant.motor_power``, ``plant.motor_work``,
        ``plant.applied_motor_torque``, ``plant.spring_power`` and ``plant.spring_deflection``.
    nominal : NominalHopper
        The reference motion and force profile, on the same clock.
    motor_torque_limit : float, optional
        For the time in saturation [N.m]; without it that metric is 0.
    """
    t = result.time
    y = result["plant.body_height"]
    force = result["plant.spring_force"]
    desired = nominal.desired_force_array(t)
    nominal_y = nominal.body_height_array(t)
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    metrics = RunMetrics()

    touchdowns = _event_times(result, "touchdown")
    liftoffs = _event_times(result, "liftoff")
    apexes = [a for a in _event_times(result, "apex") if a > t[0]]
    for index, touchdown in enumerate(touchdowns):
        liftoff = next((lo for lo in liftoffs if lo > touchdown), float("nan"))
        end = liftoff if np.isfinite(liftoff) else t[-1]
        in_stance = (t >= touchdown) & (t <= end)
        window = (t >= touchdown) & (t <= touchdown + OVERSHOOT_WINDOW)
        apex = next((a for a in apexes if np.isfinite(liftoff) and a > liftoff), float("nan"))
        apex_height = _apex_height(result, apex)
        hop = index + 1
        metrics.hops.append(
            HopMetrics(
                hop=hop,
                touchdown_time=touchdown,
                liftoff_time=liftoff,
                stance_duration=liftoff - touchdown,
                peak_force=_peak_force(result, t, force, touchdown, end, in_stance),
                force_overshoot=float((force - desired)[window].max()) if window.any() else 0.0,
                apex_time=apex,
                apex_height=apex_height,
                apex_lag=apex - nominal.apex_time(hop),
                touchdown_lag=touchdown - nominal.touchdown_time(hop),
            )
        )
    finished = [h for h in metrics.hops if np.isfinite(h.apex_time)]
    if finished:
        metrics.last_apex_phase_shift_ms = 1e3 * finished[-1].apex_lag
    if duration > 0.0:
        error = y - nominal_y
        metrics.max_body_error_mm = 1e3 * float(np.abs(error).max())
        metrics.rms_body_error_mm = 1e3 * float(np.sqrt(_integral(t, error**2) / duration))
        metrics.rms_force_error = float(np.sqrt(_integral(t, (force - desired) ** 2) / duration))
    power = result["plant.motor_power"]
    # The plant's exact work between samples, summed by the sign of each interval's work: the
    # power sampled at the communication points misses what a held torque does inside a step
    # (a trapezoid of it was 30 % off on the thesis law at 1 ms). Where the power changes sign
    # inside an interval this is a lower bound of |W+| and |W-|.
    per_interval = np.diff(result["plant.motor_work"])
    metrics.motor_positive_work = float(per_interval[per_interval > 0.0].sum())
    metrics.motor_negative_work = float(per_interval[per_interval < 0.0].sum())
    torque = result["plant.applied_motor_torque"]
    locked = not np.any(power)
    metrics.peak_motor_torque = 0.0 if locked else float(np.abs(torque).max())
    if motor_torque_limit is not None and not locked:
        saturated = np.abs(torque) >= motor_torque_limit * (1.0 - 1e-9)
        metrics.time_in_saturation = _integral(t, saturated.astype(float))
    deflection = result["plant.spring_deflection"]
    metrics.peak_spring_energy = float((0.5 * force * deflection).max())
    # Work the spring gives back to the mechanism (while it extends): -F x' where negative.
    metrics.spring_work = _integral(t, np.maximum(-result["plant.spring_power"], 0.0))
    total = metrics.spring_work + metrics.motor_positive_work
    metrics.spring_work_share = metrics.spring_work / total if total > 0.0 else float("nan")
    return metrics
