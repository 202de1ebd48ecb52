"""The thesis's claims (docs/physics.md section 5) as yes/no checks with stated criteria.

Each claim is judged on a set of six runs (scenario x passive or one force controller) with their metrics; the
criteria are fixed here, in the open, before any run, and printed in the report beside the
numbers they were applied to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cosim.analysis.metrics import RunMetrics
from cosim.analysis.resolution import EXACT, Resolution, at_resolution
from cosim.result import SimulationResult

__all__ = ["Claim", "verdict", "evaluate_claims", "Runs", "drop_is_rejected", "soft_is_rejected", "gain_dependent_claims",
           "soft_stance_motor_angles"]

Runs = dict[tuple[str, str], tuple[SimulationResult, RunMetrics]]


@dataclass
class Claim:
    """One claim and its verdict.

    Attributes
    ----------
    number : str
        ``"1"`` to ``"7"``; the two shortcomings of claim 7 are ``"7a"`` and ``"7b"``.
    text : str
        The claim as docs/physics.md states it.
    criterion : str
        What was checked, with its thresholds.
    measured : str
        The numbers the criterion was applied to, as printed (below the runs' resolution, a bound).
    holds : bool
    values : dict of str to float
        The measured numbers unrounded, by name with their unit (kept in metrics.json), where the
        printed text may show a bound instead.
    """

    number: str
    text: str
    criterion: str
    measured: str
    holds: bool
    values: dict[str, float] = field(default_factory=dict)


def verdict(number: str, holds: bool) -> str:
    """The word for a claim's verdict: ``reproduced`` or ``not reproduced``; for a known
    shortcoming (7a, 7b) ``shown`` or ``not shown``, since a shortcoming that holds means the
    flaw appears, which "reproduced" would read as a success."""
    word = "shown" if number.startswith("7") else "reproduced"
    return word if holds else f"not {word}"


def drop_is_rejected(force: RunMetrics, passive: RunMetrics) -> bool:
    """Claim 3's criterion: after the drop the force-controlled run keeps the profile and the phase
    roughly (RMS force error under half the passive run's, last-apex shift under a quarter of
    it) and its CoM deviates less than the passive one's."""
    return (force.rms_force_error < 0.5 * passive.rms_force_error
            and abs(force.last_apex_phase_shift_ms) < 0.25 * abs(passive.last_apex_phase_shift_ms)
            and force.max_body_error_mm < passive.max_body_error_mm)


def soft_is_rejected(force: RunMetrics, force_result: SimulationResult | None, passive: RunMetrics,
                     angles: tuple[float, float, float] | None = None) -> bool:
    """Claim 5's criterion: on soft ground the force-controlled run keeps the profile (RMS force
    error under half the passive run's, the leg extending to mid-stance and retracting after in
    the first soft stance) and its CoM deviates less than the passive one's. ``angles`` may give
    the motor angles of :func:`soft_stance_motor_angles` instead of the result."""
    start, middle, end = angles if angles is not None else soft_stance_motor_angles(force, force_result)
    return (force.rms_force_error < 0.5 * passive.rms_force_error and middle > start and end < middle
            and force.max_body_error_mm < passive.max_body_error_mm)


def overshoots_at_delayed_touchdown(drop: RunMetrics, nominal_peak: float) -> bool:
    """Claim 7a's criterion: F - F_d within 20 ms of the drop hop's touchdown exceeds 5 % of F*_pk."""
    return len(drop.hops) > 1 and drop.hops[1].force_overshoot > 0.05 * nominal_peak


def loses_height_on_soft_ground(soft: RunMetrics, apex_height: float) -> bool:
    """Claim 7b's criterion: an apex of the soft run more than 1 mm below y0."""
    apexes = [h.apex_height for h in soft.hops if np.isfinite(h.apex_height)]
    return bool(apexes) and min(apexes) < apex_height - 1e-3


def gain_dependent_claims(drop: RunMetrics, soft: RunMetrics, soft_angles, passive_drop: RunMetrics,
                          passive_soft: RunMetrics, nominal_peak: float, apex_height: float) -> dict[str, bool]:
    """The claims that depend on the controller (3, 5, 6 on the disturbed runs, 7a, 7b), for one
    gain setting; claims 1, 2 and 4 do not depend on the gains (1 holds exactly in the reference)."""
    return {
        "3": drop_is_rejected(drop, passive_drop),
        "5": soft_is_rejected(soft, None, passive_soft, soft_angles),
        "6": drop.spring_work_share >= 0.5 and soft.spring_work_share >= 0.5,
        "7a": overshoots_at_delayed_touchdown(drop, nominal_peak),
        "7b": loses_height_on_soft_ground(soft, apex_height),
    }


def soft_stance_motor_angles(force: RunMetrics, result: SimulationResult) -> tuple[float, float, float]:
    """Motor angle at touchdown, mid-stance and liftoff of the first soft stance (NaN if none)."""
    stance = force.hops[1] if len(force.hops) > 1 else None
    if stance is None or not np.isfinite(stance.liftoff_time):
        return float("nan"), float("nan"), float("nan")
    return _theta_profile(result, stance.touchdown_time, stance.liftoff_time)


def _theta_profile(result: SimulationResult, touchdown: float, liftoff: float) -> tuple[float, float, float]:
    t, theta = result.time, result["plant.motor_angle"]
    return tuple(float(np.interp(x, t, theta)) for x in (touchdown, 0.5 * (touchdown + liftoff), liftoff))


def _equals(value: float, floor: float) -> str:
    """``= value``, or ``< floor`` where the value is below what the runs resolve."""
    text = at_resolution(value, floor)
    return text if text.startswith("<") else f"= {text}"


def _difference(a: SimulationResult, b: SimulationResult, column: str) -> float:
    grid = a.time
    return float(np.abs(a[column] - np.interp(grid, b.time, b[column])).max())


def evaluate_claims(runs: Runs, nominal_peak: float, hop_amplitude: float, peak_spring_energy: float,
                    apex_height: float, controller: str = "force", resolution: Resolution = EXACT) -> list[Claim]:
    """Judge the seven claims on ``runs``.

    Parameters
    ----------
    runs : dict
        ``(scenario, "passive" | controller) -> (result, metrics)`` for the six runs (more
        controllers may be in it).
    nominal_peak : float
        F*_pk [N].
    hop_amplitude : float
        y0 minus the nominal minimum height [m]; "indistinguishable" is within 1 % of it.
    peak_spring_energy : float
        Nominal peak spring energy [J]; "no motor work" is within 1 % of it.
    apex_height : float
        y0 [m].
    controller : str
        The force-controlled runs' key: whose claims these are.
    resolution : Resolution
        What the runs resolve (:data:`cosim.analysis.resolution.REFERENCE_RESOLUTION` for the
        reference's): a measured number below it is printed as a bound.
    """
    runs = {**runs, **{(scenario, "force"): value for (scenario, name), value in runs.items() if name == controller}}
    claims = []
    (und_f, und_fm), (und_p, _) = runs["undisturbed", "force"], runs["undisturbed", "passive"]
    deviation = _difference(und_f, und_p, "plant.body_height")
    work = und_fm.motor_positive_work - und_fm.motor_negative_work
    claims.append(Claim(
        "1", "Undisturbed, the force-controlled hopper is indistinguishable from the passive one and its motor does no work.",
        f"max |y_force - y_passive| < 1 % of the hop amplitude ({10 * hop_amplitude:.2f} mm) and motor work "
        f"|W+| + |W-| < 1 % of the peak spring energy ({0.01 * peak_spring_energy:.3f} J)",
        f"max |dy| {_equals(1e3 * deviation, resolution.length_mm)} mm, |W+| + |W-| {_equals(work, resolution.work_j)} J",
        deviation < 0.01 * hop_amplitude and work < 0.01 * peak_spring_energy,
        {"max_deviation_mm": 1e3 * deviation, "motor_work_J": work},
    ))

    _, drop_p = runs["drop", "passive"]
    _, drop_f = runs["drop", "force"]
    drop_peak = drop_p.hops[1].peak_force if len(drop_p.hops) > 1 else float("nan")
    claims.append(Claim(
        "2", "After a drop, the passive hopper hits harder (higher peak force) and keeps a permanent phase shift.",
        "peak force of the drop hop > 1.05 F*_pk and |phase shift of the last apex| > 10 ms",
        f"drop-hop peak {drop_peak:.1f} N vs F*_pk {nominal_peak:.1f} N; last-apex shift {drop_p.last_apex_phase_shift_ms:.2f} ms",
        drop_peak > 1.05 * nominal_peak and abs(drop_p.last_apex_phase_shift_ms) > 10.0,
    ))

    claims.append(Claim(
        "3", "After a drop, the force-controlled hopper roughly keeps the nominal toe-force profile and phase, and its CoM deviates less than the passive one.",
        "RMS |F - F_d| < 50 % of the passive run's, |last-apex shift| < 25 % of the passive run's, max |y - y*| below the passive run's",
        f"RMS force error {drop_f.rms_force_error:.1f} vs {drop_p.rms_force_error:.1f} N; last-apex shift "
        f"{drop_f.last_apex_phase_shift_ms:.2f} vs {drop_p.last_apex_phase_shift_ms:.2f} ms; max CoM error "
        f"{drop_f.max_body_error_mm:.1f} vs {drop_p.max_body_error_mm:.1f} mm",
        drop_is_rejected(drop_f, drop_p),
    ))

    _, soft_p = runs["soft", "passive"]
    soft_f_result, soft_f = runs["soft", "force"]
    soft_hop = soft_p.hops[1] if len(soft_p.hops) > 1 else None
    nominal_stance = soft_p.hops[0].stance_duration
    claims.append(Claim(
        "4", "On soft ground, the passive hopper has a longer stance, a lower peak force and a phase shift.",
        "soft-hop stance > 1.05 x the first (rigid) stance, peak < 0.95 F*_pk, |last-apex shift| > 10 ms",
        f"stance {soft_hop.stance_duration:.4f} vs {nominal_stance:.4f} s; peak {soft_hop.peak_force:.1f} N; "
        f"last-apex shift {soft_p.last_apex_phase_shift_ms:.2f} ms" if soft_hop else "no soft hop",
        bool(soft_hop) and soft_hop.stance_duration > 1.05 * nominal_stance and soft_hop.peak_force < 0.95 * nominal_peak
        and abs(soft_p.last_apex_phase_shift_ms) > 10.0,
    ))

    start, middle, end = soft_stance_motor_angles(soft_f, soft_f_result)
    claims.append(Claim(
        "5", "On soft ground, the force-controlled hopper keeps the nominal force profile (extending the leg early in stance, retracting late) and its CoM deviates less.",
        "RMS |F - F_d| < 50 % of the passive run's; in the first soft stance the motor angle rises to mid-stance and falls after; max |y - y*| below the passive run's",
        f"RMS force error {soft_f.rms_force_error:.1f} vs {soft_p.rms_force_error:.1f} N; motor angle at touchdown / mid / liftoff "
        # "z": an angle that rounds to zero is printed without its sign, which is roundoff: the
        # touchdown angle is zero to roundoff, and its printed sign differed between CPython
        # 3.11.7 and 3.11.2 with the same numpy and scipy.
        f"{start:z.3f} / {middle:z.3f} / {end:z.3f} rad; max CoM error {soft_f.max_body_error_mm:.1f} vs {soft_p.max_body_error_mm:.1f} mm",
        soft_is_rejected(soft_f, soft_f_result, soft_p),
    ))

    shares = {name: runs[name, "force"][1].spring_work_share for name in ("undisturbed", "drop", "soft")}
    claims.append(Claim(
        "6", "The spring does most of the mechanical work; the motor works only against disturbances.",
        "spring share of the positive mechanical work >= 50 % in every force-controlled run, and claim 1's motor-work test undisturbed",
        ", ".join(f"{name} {100 * share:.0f} %" for name, share in shares.items()) + f"; undisturbed motor work {at_resolution(work, resolution.work_j)} J",
        all(share >= 0.5 for share in shares.values()) and work < 0.01 * peak_spring_energy,
    ))

    overshoot = drop_f.hops[1].force_overshoot if len(drop_f.hops) > 1 else float("nan")
    soft_apexes = [h.apex_height for h in soft_f.hops if np.isfinite(h.apex_height)]
    claims.append(Claim(
        "7a", "Known shortcoming: force overshoot at a delayed touchdown.",
        "drop, force-controlled: F - F_d within 20 ms of the delayed touchdown exceeds 5 % of F*_pk",
        f"overshoot {overshoot:.1f} N (5 % of F*_pk = {0.05 * nominal_peak:.1f} N)",
        overshoots_at_delayed_touchdown(drop_f, nominal_peak),
    ))
    claims.append(Claim(
        "7b", "Known shortcoming: steady-state force error without an integral term, losing height over hops on soft ground.",
        "soft, force-controlled: an apex more than 1 mm below y0",
        f"apex heights after each hop {', '.join(f'{1e3 * (a - apex_height):+.2f}' for a in soft_apexes)} mm from y0",
        loses_height_on_soft_ground(soft_f, apex_height),
    ))
    return claims
