"""The claims judged on constructed runs on both sides of each printed threshold: claim 1 (the
undisturbed force-controlled hopper is the passive one, and its motor does no work).

The runs are the passive reference's, the force-controlled ones made from them by moving the body
and setting the motor's work: what the criterion prints is what it checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller import NominalHopper
from cosim.analysis.claims import evaluate_claims
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.reference import simulate_reference
from cosim.result import SimulationResult
from ground import scenario
from plant import PlantParameters

NOMINAL = NominalHopper()
AMPLITUDE = NOMINAL.initial_body_height - NOMINAL.minimum_body_height
PEAK_ENERGY = 0.5 * NOMINAL.peak_force**2 / NOMINAL.spring_stiffness


@pytest.fixture(scope="module")
def passive_runs() -> dict:
    runs = {}
    for name in ("undisturbed", "drop", "soft"):
        result = simulate_reference(PlantParameters(motor_locked=True), scenario(name), None, 3.0 * NOMINAL.period)
        runs[name, "passive"] = (result, compute_metrics(result, NOMINAL))
    return runs


def _claim_1(passive_runs: dict, deviation: float, work: float):
    """Claim 1 with the force run the passive one moved up by ``deviation`` [m] and doing ``work`` [J]."""
    result, metrics = passive_runs["undisturbed", "passive"]
    moved = SimulationResult(result.time, {**result.columns, "plant.body_height": result["plant.body_height"] + deviation}, result.events)
    runs = {**passive_runs, **{(s, "force"): passive_runs[s, "passive"] for s in ("drop", "soft")},
            ("undisturbed", "force"): (moved, dataclasses.replace(metrics, motor_positive_work=work, motor_negative_work=0.0))}
    (claim,) = [c for c in evaluate_claims(runs, NOMINAL.peak_force, AMPLITUDE, PEAK_ENERGY, NOMINAL.initial_body_height) if c.number == "1"]
    return claim


@pytest.mark.parametrize("share_of_deviation, share_of_work, holds", [
    (0.0, 0.0, True),
    (0.0099, 0.0, True), (0.0101, 0.0, False),   # max |dy| against 1 % of the hop amplitude
    (0.0, 0.0099, True), (0.0, 0.0101, False),   # |W+| + |W-| against 1 % of the peak spring energy
])
def test_claim_1_holds_exactly_inside_the_thresholds_it_prints(passive_runs, share_of_deviation, share_of_work, holds):
    claim = _claim_1(passive_runs, share_of_deviation * AMPLITUDE, share_of_work * PEAK_ENERGY)
    assert claim.holds is holds
    assert f"({10 * AMPLITUDE:.2f} mm)" in claim.criterion and f"({0.01 * PEAK_ENERGY:.3f} J)" in claim.criterion
    assert np.isclose(1e-3 * float(claim.measured.split("=")[1].split()[0]), share_of_deviation * AMPLITUDE, rtol=1e-2, atol=1e-9)


# -- the other claims' criteria, on both sides of each bound ---------------------------------------
from cosim.analysis.claims import (  # noqa: E402
    drop_is_rejected,
    loses_height_on_soft_ground,
    overshoots_at_delayed_touchdown,
    soft_is_rejected,
)
from cosim.analysis.metrics import RunMetrics  # noqa: E402


def _run(rms=10.0, shift=1.0, deviation=5.0, hops=(), share=0.6) -> RunMetrics:
    return RunMetrics(hops=list(hops), last_apex_phase_shift_ms=shift, max_body_error_mm=deviation, rms_force_error=rms,
                      spring_work_share=share)


PASSIVE = _run(rms=100.0, shift=20.0, deviation=50.0)


@pytest.mark.parametrize("force, rejected", [
    (_run(rms=49.9, shift=4.99, deviation=49.9), True),
    (_run(rms=50.1, shift=4.99, deviation=49.9), False),   # RMS force error against half the passive run's
    (_run(rms=49.9, shift=5.01, deviation=49.9), False),   # last-apex shift against a quarter of it
    (_run(rms=49.9, shift=-5.01, deviation=49.9), False),  # in either direction
    (_run(rms=49.9, shift=4.99, deviation=50.1), False),   # CoM deviation against the passive run's
])
def test_claim_3_drop_rejection(force, rejected):
    assert drop_is_rejected(force, PASSIVE) is rejected


@pytest.mark.parametrize("force, angles, rejected", [
    (_run(rms=49.9, deviation=49.9), (0.0, 0.1, 0.05), True),
    (_run(rms=50.1, deviation=49.9), (0.0, 0.1, 0.05), False),
    (_run(rms=49.9, deviation=50.1), (0.0, 0.1, 0.05), False),
    (_run(rms=49.9, deviation=49.9), (0.1, 0.1, 0.05), False),  # the leg must extend to mid-stance
    (_run(rms=49.9, deviation=49.9), (0.0, 0.1, 0.1), False),   # and retract after
])
def test_claim_5_soft_rejection(force, angles, rejected):
    assert soft_is_rejected(force, None, PASSIVE, angles) is rejected


def test_claims_7a_and_7b_shortcomings_at_their_bounds(passive_runs):
    _, metrics = passive_runs["drop", "passive"]
    hops = metrics.hops
    peak = NOMINAL.peak_force
    for share, shown in ((0.0499, False), (0.0501, True)):
        drop = _run(hops=[hops[0], dataclasses.replace(hops[1], force_overshoot=share * peak)])
        assert overshoots_at_delayed_touchdown(drop, peak) is shown
    y0 = NOMINAL.initial_body_height
    for below, shown in ((0.9e-3, False), (1.1e-3, True)):
        soft = _run(hops=[dataclasses.replace(hops[0], apex_height=y0), dataclasses.replace(hops[1], apex_height=y0 - below)])
        assert loses_height_on_soft_ground(soft, y0) is shown


def _claims(passive_runs, **changes):
    """Every claim, with the passive drop and soft runs' metrics changed as given."""
    runs = dict(passive_runs)
    for name, change in changes.items():
        result, metrics = runs[name, "passive"]
        runs[name, "passive"] = (result, change(metrics))
    runs.update({(s, "force"): passive_runs[s, "passive"] for s in ("undisturbed", "drop", "soft")})
    return {c.number: c.holds for c in evaluate_claims(runs, NOMINAL.peak_force, AMPLITUDE, PEAK_ENERGY, NOMINAL.initial_body_height)}


@pytest.mark.parametrize("peak_share, shift, holds", [(1.051, 10.1, True), (1.049, 10.1, False), (1.051, 9.9, False), (1.051, -10.1, True)])
def test_claim_2_the_passive_drop_hits_harder_and_shifts(passive_runs, peak_share, shift, holds):
    def change(m):
        return dataclasses.replace(m, last_apex_phase_shift_ms=shift,
                                   hops=[m.hops[0], dataclasses.replace(m.hops[1], peak_force=peak_share * NOMINAL.peak_force), *m.hops[2:]])
    assert _claims(passive_runs, drop=change)["2"] is holds


@pytest.mark.parametrize("stance_share, peak_share, shift, holds", [
    (1.051, 0.949, 10.1, True), (1.049, 0.949, 10.1, False), (1.051, 0.951, 10.1, False), (1.051, 0.949, 9.9, False),
])
def test_claim_4_the_passive_soft_hop_is_longer_and_weaker(passive_runs, stance_share, peak_share, shift, holds):
    def change(m):
        first = m.hops[0]
        soft_hop = dataclasses.replace(m.hops[1], stance_duration=stance_share * first.stance_duration,
                                       peak_force=peak_share * NOMINAL.peak_force)
        return dataclasses.replace(m, last_apex_phase_shift_ms=shift, hops=[first, soft_hop, *m.hops[2:]])
    assert _claims(passive_runs, soft=change)["4"] is holds


@pytest.mark.parametrize("share, holds", [(0.5, True), (0.499, False)])
def test_claim_6_the_spring_does_half_the_work_in_every_run(passive_runs, share, holds):
    runs = dict(passive_runs)
    for s in ("undisturbed", "drop", "soft"):
        result, metrics = passive_runs[s, "passive"]
        runs[s, "force"] = (result, dataclasses.replace(metrics, spring_work_share=share if s == "soft" else 0.9,
                                                        motor_positive_work=0.0, motor_negative_work=0.0))
    (claim,) = [c for c in evaluate_claims(runs, NOMINAL.peak_force, AMPLITUDE, PEAK_ENERGY, NOMINAL.initial_body_height) if c.number == "6"]
    assert claim.holds is holds
