"""The monolithic reference against the analytic passive hopper, and force = passive undisturbed.

The reference runs Radau at rtol 1e-10, atol 1e-12 with events located by scipy's root finder
on the dense output; its global error over three hops is about 1e-9 in time and state (checked
below by the energy drift of the conservative passive runs), so analytic comparisons use 1e-7.
"""

import math

import numpy as np
import pytest

from controller import ForceControllerParameters, NominalHopper
from cosim.analysis.cases import reference_case
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.reference import simulate_reference
from ground import scenario
from plant import PlantParameters

NOMINAL = NominalHopper()
T = NOMINAL.period


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("undisturbed", "drop", "soft"):
        for kind in ("passive", "force"):
            case = reference_case(name, kind)
            out[name, kind] = simulate_reference(case.plant, case.schedule, case.controller, 3 * T)
    return out


def test_passive_reference_matches_the_analytic_values(runs):
    expected = {
        "undisturbed": ([500.1928] * 3, [NOMINAL.stance_duration] * 3, [0.0, 0.0]),
        "drop": ([500.1928, 607.8, 500.1928], [NOMINAL.stance_duration, 0.1116, NOMINAL.stance_duration], [0.0, 0.06772]),
        "soft": ([500.1928, 390.8, 390.8], [NOMINAL.stance_duration, 0.1711, 0.1711], [0.0, 0.05614]),
    }
    for name, (peaks, stances, lags) in expected.items():
        metrics = compute_metrics(runs[name, "passive"], NOMINAL)
        hops = metrics.hops[:3]
        assert [h.peak_force for h in hops] == pytest.approx(peaks, abs=0.05), name
        assert [h.stance_duration for h in hops] == pytest.approx(stances, abs=5e-5), name
        assert [h.apex_lag for h in hops[:2]] == pytest.approx(lags, abs=5e-6), name


def test_passive_reference_conserves_energy(runs):
    for name in ("undisturbed", "drop", "soft"):
        energy = runs[name, "passive"]["plant.mechanical_energy"]
        assert energy.max() - energy.min() < 1e-8, name


def test_force_controlled_undisturbed_is_the_passive_hopper(runs):
    force, passive = runs["undisturbed", "force"], runs["undisturbed", "passive"]
    common = np.intersect1d(force.time, passive.time)
    assert len(common) > 2000
    y_force = np.interp(common, force.time, force["plant.body_height"])
    y_passive = np.interp(common, passive.time, passive["plant.body_height"])
    assert np.abs(y_force - y_passive).max() < 1e-8
    assert np.abs(force["plant.motor_angle"]).max() < 1e-8
    assert abs(force["plant.motor_work"][-1]) < 1e-9
    metrics = compute_metrics(force, NOMINAL, 25.0)
    assert metrics.motor_positive_work < 1e-9 and metrics.motor_negative_work > -1e-9


def test_reference_samples_are_dense_and_hold_every_event(runs):
    result = runs["drop", "force"]
    assert np.all(np.diff(result.time) > 0)
    assert np.diff(result.time).max() <= 5e-4 + 1e-12
    for event in result.events:
        assert np.min(np.abs(result.time - event.time)) < 1e-15
    assert result.time[-1] == pytest.approx(3 * T, abs=1e-15)


def test_overrides_reach_the_physics():
    case = reference_case("drop", "force", ["controller.force_kp=50", "plant.body_mass=12", "ground.drop_depth=0.02"])
    assert case.controller.force_kp == 50.0
    assert case.plant.body_mass == 12.0 and case.controller.body_mass == 12.0  # shared nominal parameter
    assert case.schedule.changes[0].surface.height == -0.02


@pytest.mark.parametrize(
    "args, message",
    [
        (("dorp", "force", []), "did you mean 'drop'"),
        (("drop", "forse", []), "did you mean 'force'"),
        (("drop", "force", ["controler.force_kp=1"]), "did you mean 'controller'"),
        (("drop", "force", ["controller.force_kpp=1"]), "did you mean 'force_kp'"),
        (("drop", "force", ["controller.force_kp=abc"]), "not a number"),
        (("drop", "force", ["controller.force_kp=nan"]), "not finite"),
        (("drop", "force", ["plant.body_mass=-1"]), "body_mass must be > 0, got -1.0"),
        (("drop", "passive", ["controller.force_kp=1"]), "none in this run"),
    ],
)
def test_bad_cases_are_refused_with_a_clear_message(args, message):
    with pytest.raises(ValueError, match=message):
        reference_case(*args)


def test_reference_refuses_inconsistent_arguments():
    with pytest.raises(ValueError, match="locked motor"):
        simulate_reference(PlantParameters(motor_locked=True), scenario("drop"), ForceControllerParameters(), 1.0)
    with pytest.raises(ValueError, match="stop_time"):
        simulate_reference(PlantParameters(motor_locked=True), scenario("drop"), None, math.nan)
