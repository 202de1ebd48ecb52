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
