"""The predictive sampled law: its promises on the exact plant, what it reads, its memory."""

import ast
import inspect
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support.physics_loop import run_predictive, run_sampled

from controller import (
    FLIGHT_MODE,
    FORCE_MODE,
    NominalHopper,
    PredictiveControllerParameters,
    PredictiveForceController,
)
from controller import predictive as predictive_module
from ground import random_terrain, scenario
from plant import PlantParameters

NOMINAL = NominalHopper()
T = NOMINAL.period
STEPS = int(3 * T / 1e-3)
DEFAULTS = PredictiveControllerParameters()


@pytest.fixture(scope="module")
def passive():
    return run_sampled(PlantParameters(motor_locked=True), scenario("undisturbed"), None, 1e-3, STEPS)


@pytest.fixture(scope="module")
def runs():
    return {name: run_predictive(PlantParameters(), scenario(name), DEFAULTS, 1e-3, STEPS) for name in ("undisturbed", "drop", "soft")}


def _works(run) -> tuple[float, float]:
    """Positive and negative motor work [J], each step's exact net work (the plant's) summed by sign."""
    per_step = np.diff(run["motor_work"])
    return float(per_step[per_step > 0].sum()), float(per_step[per_step < 0].sum())


def test_undisturbed_it_is_the_passive_hopper_at_a_1_ms_hold(runs, passive):
    """The issue's target: max |y - y_passive| <= 0.1 mm and |W+| + |W-| <= 0.01 J."""
    run = runs["undisturbed"]
    deviation = np.abs(run["body_height"] - passive["body_height"]).max()
    positive, negative = _works(run)
    assert deviation <= 1e-4, deviation
    assert positive - negative <= 0.01, (positive, negative)
    # Measured 0.0035 mm and 0.0009 J: far inside the target, not at its edge.
    assert deviation < 1e-5 and positive - negative < 0.002


def test_the_thesis_law_misses_the_same_target(passive):
    """The comparison the law is for: the thesis law held over 1 ms drifts 7.4 mm."""
    from controller import ForceControllerParameters

    thesis = run_sampled(PlantParameters(), scenario("undisturbed"), ForceControllerParameters(), 1e-3, STEPS)
    assert np.abs(thesis["body_height"] - passive["body_height"]).max() > 5e-3


def test_it_rejects_the_drop_and_the_soft_ground(runs):
    nominal = NOMINAL.body_height_array(runs["drop"]["time"])
    drop = np.abs(runs["drop"]["body_height"] - nominal).max()
    soft = np.abs(runs["soft"]["body_height"] - nominal).max()
    # Passive: 97 and 120 mm; the thesis law in the reference 38 and 48 mm (docs/physics.md, report).
    assert drop < 0.012 and soft < 0.002, (drop, soft)
    for name in ("drop", "soft"):
        assert runs[name]["stance_peak_force"].max() <= 1.1 * NOMINAL.peak_force
        assert np.abs(runs[name]["motor_torque"]).max() <= DEFAULTS.motor_torque_limit


def test_the_body_estimate_follows_the_body(runs):
    """Dead reckoning from the force sensor: the force between samples is a cubic, or a line from
    zero across a touchdown or liftoff inside the step (measured: 2 um, 3 um/s undisturbed)."""
    for run in runs.values():
        assert np.abs(run["body_height_estimate"] - run["body_height"]).max() < 2e-5
        assert np.abs(run["body_velocity_estimate"] - run["body_velocity"]).max() < 1e-4


def test_on_soft_ground_it_finds_the_series_stiffness(runs):
    """1 / (1/k + c_g) = 5000 N/m on the soft ground, found from the leg's own travel."""
    run = runs["soft"]
    stance = (run["time"] > 0.45) & (run["spring_force"] > 100.0)
    # The touchdown point is taken from the first loaded sample, so the first estimates are
    # a few per cent high; they settle within 1 %.
    assert run["series_stiffness_estimate"][stance] == pytest.approx(5000.0, rel=0.05)
    assert np.median(run["series_stiffness_estimate"][stance]) == pytest.approx(5000.0, rel=0.01)
    rigid = (run["time"] < T) & (run["spring_force"] > 100.0)
    assert run["series_stiffness_estimate"][rigid] == pytest.approx(1.0e4, rel=1e-6)


def test_on_random_terrain_it_deviates_less_than_the_thesis_law():
    """Not tuned to the three scenarios: five random terrains (heights +-5 cm, compliance up to
    1e-4 m/N) against the thesis law, sampled the same way."""
    from controller import ForceControllerParameters

    ours, theirs = [], []
    for seed in range(5):
        schedule = random_terrain(seed, 3)
        nominal = NOMINAL.body_height_array(np.arange(STEPS + 1) * 1e-3)
        ours.append(np.abs(run_predictive(PlantParameters(), schedule, DEFAULTS, 1e-3, STEPS)["body_height"] - nominal).max())
        theirs.append(np.abs(run_sampled(PlantParameters(), schedule, ForceControllerParameters(), 1e-3, STEPS)["body_height"] - nominal).max())
    assert max(ours) < max(theirs) and np.median(ours) < 0.5 * np.median(theirs), (ours, theirs)


def test_it_reads_only_what_the_robot_measures():
    """No ground height, compliance or schedule: the law's module, and every module of the
    controller package it can reach, imports nothing of the plant, the ground, the master or the
    FMUs (only its siblings and libraries); its one entry point takes the clock and the four
    measurements."""
    tree = ast.parse(Path(predictive_module.__file__).read_text())
    siblings = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level == 1}
    assert siblings == {"force", "model"}, siblings
    for path in Path(predictive_module.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 else (
                [alias.name for alias in node.names] if isinstance(node, ast.Import) else [])
            for name in names:
                assert name.split(".")[0] not in {"plant", "ground", "cosim", "fmus"}, (path.name, name)
    signature = inspect.signature(PredictiveForceController.evaluate)
    required = [name for name, p in signature.parameters.items() if p.default is inspect.Parameter.empty]
    assert required == ["self", "time", "spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"]
    # The rest are the adaptive law's hooks (its own estimates), off by default: the law alone
    # estimates them itself from the same measurements.
    hooks = {name: p.default for name, p in signature.parameters.items() if name not in required}
    assert hooks == {"body": None, "torque_bounds": None, "release": False, "series_stiffness": None}


def test_replaying_its_inputs_gives_its_outputs(runs):
    """Its torques are a function of the measurements and the clock alone: played back into a
    fresh law, the drop run's inputs give the same torques bit for bit."""
    run = runs["drop"]
    law = PredictiveForceController(DEFAULTS)
    torques = []
    for t, *measured in run["inputs"]:
        torques.append(law.evaluate(t, *measured).motor_torque)
        law.advance(t, 1e-3)
    np.testing.assert_array_equal(np.array(torques), run["motor_torque"])


def test_evaluate_changes_nothing_and_advance_commits_only_what_was_evaluated():
    law = PredictiveForceController()
    first = law.evaluate(0.0, 0.0, 0.0, 0.0, 0.0)
    assert law.evaluate(0.0, 0.0, 0.0, 0.0, 0.0) == first and law.memory == law.initial_memory()
    with pytest.raises(ValueError, match="no evaluation at time 0.001"):
        law.advance(1e-3, 1e-3)
    with pytest.raises(ValueError, match="step_size must be a finite number > 0, got 0.0"):
        law.advance(0.0, 0.0)
    law.advance(0.0, 2e-3)
    assert law.memory.sample_time == 0.0 and law.memory.hold == 2e-3
    saved = law.memory
    after = law.evaluate(2e-3, 0.0, 0.0, 0.0, 0.0)
    law.advance(2e-3, 2e-3)
    law.restore(saved)
    assert law.evaluate(2e-3, 0.0, 0.0, 0.0, 0.0) == after


def test_in_free_fall_it_holds_the_leg_and_knows_the_body():
    """Before the nominal touchdown nothing is wrong: zero torque, flight mode, and the estimate is
    the free fall from the apex."""
    law = PredictiveForceController()
    for n in range(100):
        out = law.evaluate(n * 1e-3, 0.0, 0.0, 0.0, 0.0)
        law.advance(n * 1e-3, 1e-3)
    assert out.motor_torque == 0.0 and out.mode == FLIGHT_MODE
    assert out.body_height_estimate == pytest.approx(DEFAULTS.initial_body_height - 0.5 * 9.81 * 0.099**2, abs=1e-12)
    assert out.body_velocity_estimate == pytest.approx(-9.81 * 0.099, abs=1e-12)


def test_a_missing_ground_starts_the_search():
    """Past the nominal touchdown with no force, the law extends the leg (force mode, positive
    torque) and asks for the nominal force."""
    law = PredictiveForceController()
    t = 0.0
    while t < NOMINAL.fall_time + 5e-3:
        out = law.evaluate(t, 0.0, 0.0, 0.0, 0.0)
        law.advance(t, 1e-3)
        t += 1e-3
    assert out.mode == FORCE_MODE and out.motor_torque > 0.0 and out.desired_force > 0.0


def test_the_torque_is_chosen_for_the_end_of_the_hold():
    """In stance with the nominal force and its rate, the held torque keeps the motor velocity at
    zero at the end of the step: it carries the spring torque's change over the step."""
    law = PredictiveForceController()
    rho = DEFAULTS.output_radius / DEFAULTS.gear_ratio
    inertia = DEFAULTS.rotor_inertia
    for hold in (1e-3, 4e-3):
        torque = law._torque_for_velocity(0.0, 0.0, 300.0, 5000.0, 1e4, True, hold)
        # Mean spring torque over the hold, to first order: rho (F + F' h / 2).
        assert torque == pytest.approx(rho * (300.0 + 5000.0 * hold / 2), rel=2e-3)
        # In flight the motor is a free inertia.
        assert law._torque_for_velocity(10.0, 0.0, 0.0, 0.0, 1e4, False, hold) == pytest.approx(inertia * 10.0 / hold)


@pytest.mark.parametrize("name, value, message", [
    ("body_mass", 0.0, "body_mass must be > 0"),
    ("authority_share", 1.5, "authority_share must be <= 1"),
    ("force_cap_ratio", 0.9, "force_cap_ratio must be >= 1"),
    ("correction_limit", -1.0, "correction_limit must be >= 0"),
    ("com_bandwidth", math.nan, "com_bandwidth must be a finite number"),
    ("initial_hold", True, "initial_hold must be a finite number"),
])
def test_parameters_name_what_is_wrong(name, value, message):
    with pytest.raises(ValueError, match=f"PredictiveControllerParameters.{message}"):
        replace(DEFAULTS, **{name: value})


def test_measurements_a_step_late_are_dated_and_predicted():
    """As under Jacobi: taken for current, measurements one step old cost the undisturbed hopper
    millimetres; dated and predicted over the held torque (``measurement_delay_steps = 1``),
    the hopper is the passive one again and the estimate follows the body."""
    passive = run_sampled(PlantParameters(motor_locked=True), scenario("undisturbed"), None, 1e-3, STEPS)
    undated = run_predictive(PlantParameters(), scenario("undisturbed"), DEFAULTS, 1e-3, STEPS, late=True)
    dated = run_predictive(PlantParameters(), scenario("undisturbed"), replace(DEFAULTS, measurement_delay_steps=1), 1e-3,
                           STEPS, late=True)
    assert np.abs(undated["body_height"] - passive["body_height"]).max() > 5e-3
    assert np.abs(dated["body_height"] - passive["body_height"]).max() < 1e-4
    assert np.abs(dated["body_height_estimate"] - dated["body_height"]).max() < 1e-5
    soft = run_predictive(PlantParameters(), scenario("soft"), replace(DEFAULTS, measurement_delay_steps=1), 1e-3, STEPS, late=True)
    assert np.abs(soft["body_height"] - NOMINAL.body_height_array(soft["time"])).max() < 2e-3
    with pytest.raises(ValueError, match="measurement_delay_steps must be 0 or 1, got 2"):
        replace(DEFAULTS, measurement_delay_steps=2)


@pytest.mark.parametrize("compliance", [0.0, 1.0e-4])
@pytest.mark.parametrize("torque", [-7.0, 3.0, 18.0])
def test_the_prediction_over_a_held_torque_is_the_exact_plant(torque, compliance):
    """What a late measurement is predicted over: from a stance state, the plant's exact step
    under the held torque, and in flight the free fall and free motor, to round-off."""
    from plant import HopperPlant, PlantState

    law = PredictiveForceController()
    series = 1.0 / (1.0 / 1.0e4 + compliance)
    for state in (PlantState(0.0, 0.12, -0.8, 0.4, 3.0, True), PlantState(0.0, 0.20, -0.5, -0.3, 2.0, False)):
        plant = HopperPlant(PlantParameters())
        plant.reset(state, 0.0, compliance)
        before = plant.outputs()
        plant.step(2e-3, torque, 0.0, compliance)
        after = plant.outputs()
        predicted = law._predict(2e-3, torque, before.spring_deflection, before.spring_deflection_rate, before.motor_angle,
                                 before.motor_velocity, before.body_height, before.body_velocity, series)
        exact = (after.spring_deflection, after.spring_deflection_rate, after.motor_angle, after.motor_velocity,
                 after.body_height, after.body_velocity)
        np.testing.assert_allclose(predicted, exact, rtol=1e-9, atol=1e-12)


def test_dead_reckoning_is_exact_for_the_force_it_assumes():
    """Between two samples: a cubic force (integrated exactly), and a touchdown or liftoff inside
    the interval with a force linear on the loaded side. The body state after one interval is the
    analytic one."""
    k, m, g = DEFAULTS.spring_stiffness, DEFAULTS.body_mass, DEFAULTS.gravity
    h, y0, v0 = 2e-3, 0.15, -1.2

    def after(force, rate):
        law = PredictiveForceController()
        law.restore(law.initial_memory()._replace(sample_time=0.0, spring_deflection=force(0.0) / k,
                                                  spring_deflection_rate=rate(0.0) / k, body_height=y0, body_velocity=v0))
        return law.body_state(h, force(h) / k, rate(h) / k)

    def analytic(force):
        from scipy.integrate import quad

        impulse = quad(force, 0.0, h, points=[0.4 * h], epsabs=1e-15)[0]
        moment = quad(lambda s: (h - s) * force(s), 0.0, h, points=[0.4 * h], epsabs=1e-15)[0]
        return y0 + v0 * h + moment / m - g * h * h / 2.0, v0 + impulse / m - g * h

    cubic = (lambda s: 100.0 + 3.0e4 * s - 2.0e6 * s * s + 4.0e8 * s**3, lambda s: 3.0e4 - 4.0e6 * s + 1.2e9 * s * s)
    touchdown = (lambda s: max(0.0, 1.5e4 * (s - 0.4 * h)), lambda s: 1.5e4 if s > 0.4 * h else 0.0)
    liftoff = (lambda s: max(0.0, 30.0 - 2.5e4 * s), lambda s: -2.5e4 if 30.0 - 2.5e4 * s > 0.0 else 0.0)
    for force, rate in (cubic, touchdown, liftoff):
        np.testing.assert_allclose(after(force, rate), analytic(force), rtol=0.0, atol=1e-13)


def test_on_a_raised_ground_it_lands_once_a_hop_and_keeps_the_body_ballistic():
    """The ground 4 cm higher from the second hop on: the toe finds it early, is held on it
    with the touch force while the leg gives way, and after liftoff the leg is not extended back
    into it (one touchdown a hop), so the body stays near the nominal."""
    from ground import GroundChange, GroundSchedule, GroundSurface

    raised = GroundSchedule(GroundSurface(0.0, 0.0), (GroundChange(GroundSurface(0.04, 0.0), after_liftoff=1),), "raised")
    run = run_predictive(PlantParameters(), raised, DEFAULTS, 1e-3, STEPS)
    touchdowns = [e for e in run["events"] if e.kind == "touchdown"]
    assert len(touchdowns) == 3, [round(e.time, 4) for e in touchdowns]
    assert np.abs(run["body_height"] - NOMINAL.body_height_array(run["time"])).max() < 0.004


def test_in_flight_the_leg_returns_to_its_rest_angle_for_the_next_touchdown(runs):
    """After the drop hop's stance (the leg extended by about 2 rad), the retract loop brings the
    motor back to theta0 before the next nominal touchdown."""
    run = runs["drop"]
    theta = run["motor_angle"]
    assert theta.max() > 1.5
    before_third = np.searchsorted(run["time"], NOMINAL.touchdown_time(3) - 2e-3)
    assert abs(theta[before_third] - DEFAULTS.initial_motor_angle) < 1e-3
    assert abs(run["motor_velocity"][before_third]) < 1e-2
    # At its 30 Hz: within 0.01 rad 60 ms after the liftoff (measured 0.004; at 10 Hz 0.06).
    liftoff = [e.time for e in run["events"] if e.kind == "liftoff"][1]
    assert abs(theta[np.searchsorted(run["time"], liftoff + 0.06)] - DEFAULTS.initial_motor_angle) < 0.01


def test_the_bounds_of_the_shares_are_allowed():
    assert replace(DEFAULTS, authority_share=1.0, force_cap_ratio=1.0).authority_share == 1.0
