"""The exact stepper with a free motor, its events, limits, outputs and validation."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import HopperPlant, PlantParameters, PlantState

P = PlantParameters()


def integrate(state, torque, ground_height, compliance, duration, contact):
    """Independent numerical solution of docs/physics.md's equations with a held torque (DOP853)."""
    k_e = 1.0 / (1.0 / P.spring_stiffness + compliance)
    rho, J = P.transmission, P.rotor_inertia
    rest = P.actuator_rest_length + P.spring_rest_length

    def rhs(t, s):
        force = k_e * (ground_height + rest - s[0] + rho * s[2]) if contact else 0.0
        return [s[1], force / P.body_mass - P.gravity, s[3], (torque - rho * force) / J]

    sol = solve_ivp(rhs, (0, duration), state, method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:, -1]


@pytest.mark.parametrize("torque", [0.0, 3.0, -7.5])
@pytest.mark.parametrize("compliance", [0.0, 1e-4])
def test_stance_with_held_torque_matches_numerical_integration(torque, compliance):
    # Start in stance: body 1 cm below the touchdown height, moving down, motor spinning.
    start = PlantState(0.0, 0.14, -0.8, 0.05, 2.0, True)
    plant = HopperPlant(P)
    plant.reset(start, 0.0, compliance)
    duration = 0.004  # short enough that no liftoff happens
    events = plant.step(duration, torque, 0.0, compliance)
    assert events == []
    expected = integrate([0.14, -0.8, 0.05, 2.0], torque, 0.0, compliance, duration, True)
    got = plant.state
    # DOP853 at rtol 1e-13 is good to about 1e-12 here; the closed form is better.
    assert [got.body_height, got.body_velocity, got.motor_angle, got.motor_velocity] == pytest.approx(expected, abs=1e-10)


def test_flight_with_held_torque_is_a_parabola_in_both_coordinates():
    plant = HopperPlant(P)
    assert plant.step(0.05, 0.1, 0.0, 0.0) == []  # 0.9 mm of leg extension: still in flight
    alpha = 0.1 / P.rotor_inertia
    assert plant.state.motor_angle == pytest.approx(0.5 * alpha * 0.05**2, rel=1e-14)
    assert plant.state.motor_velocity == pytest.approx(alpha * 0.05, rel=1e-14)
    assert plant.state.body_height == pytest.approx(0.2275 - 0.5 * 9.81 * 0.05**2, abs=1e-15)
    # Motor work over a segment is exactly tau * delta theta.
    assert plant.state.motor_work == pytest.approx(0.1 * plant.state.motor_angle, rel=1e-14)
    assert plant.state.motor_work == pytest.approx(0.5 * P.rotor_inertia * plant.state.motor_velocity**2, rel=1e-12)


def test_touchdown_with_a_moving_motor_is_located_on_the_exact_solution():
    # Extending the leg in flight (positive torque) brings touchdown earlier; the event time
    # must solve the overlap quadratic exactly.
    plant = HopperPlant(P)
    events = plant.step(0.2, 2.0, 0.0, 0.0)
    touchdown = next(e for e in events if e.kind == "touchdown")
    alpha = 2.0 / P.rotor_inertia
    t = touchdown.time
    overlap = P.actuator_rest_length + P.spring_rest_length - (0.2275 - 0.5 * 9.81 * t * t) + P.transmission * 0.5 * alpha * t * t
    assert overlap == pytest.approx(0.0, abs=1e-15)
    assert t < 0.1256989


def test_torque_command_is_clipped_to_the_limit():
    plant = HopperPlant(P)
    plant.step(0.01, 1e3, 0.0, 0.0)
    assert plant.outputs().applied_motor_torque == 25.0
    assert plant.state.motor_velocity == pytest.approx(25.0 / P.rotor_inertia * 0.01, rel=1e-14)
    plant.step(0.01, -1e3, 0.0, 0.0)
    assert plant.outputs().applied_motor_torque == -25.0
    assert plant.outputs().motor_power == pytest.approx(-25.0 * plant.state.motor_velocity)


def test_locked_motor_ignores_the_command_and_holds_the_spring_torque():
    plant = HopperPlant(PlantParameters(motor_locked=True))
    plant.step(0.15, 20.0, 0.0, 0.0)
    out = plant.outputs()
    assert out.motor_angle == 0.0 and out.motor_velocity == 0.0
    assert out.in_contact
    assert out.applied_motor_torque == pytest.approx(P.transmission * out.spring_force)
    assert out.motor_power == 0.0


def test_outputs_are_consistent_in_stance_on_soft_ground():
    plant = HopperPlant(PlantParameters(motor_locked=True))
    plant.step(0.15, 0.0, 0.0, 1e-4)
    out = plant.outputs()
    assert out.in_contact
    assert out.spring_deflection == pytest.approx(out.spring_force / 1e4)
    assert out.ground_deflection == pytest.approx(out.spring_force * 1e-4)
    assert out.toe_height == pytest.approx(-out.ground_deflection)
    # The leg geometry closes: body - actuator - (compressed spring) = toe.
    assert out.body_height - 0.05 - (0.10 - out.spring_deflection) == pytest.approx(out.toe_height, abs=1e-15)
    assert out.spring_power == pytest.approx(out.spring_force * out.spring_deflection_rate)


def test_spring_bottoming_is_an_event_and_a_flag():
    # Dropped from 1 m the 10 kg body compresses the 10 cm spring fully.
    plant = HopperPlant(PlantParameters(motor_locked=True, initial_body_height=1.0))
    events = []
    flagged = False
    for _ in range(600):
        events += plant.step(1e-3, 0.0, 0.0, 0.0)
        flagged |= plant.outputs().spring_bottomed
    kinds = [e.kind for e in events]
    assert "spring_bottomed" in kinds and flagged
    bottom = next(e for e in events if e.kind == "spring_bottomed")
    assert bottom.body_height == pytest.approx(0.05, abs=1e-13)  # 0.15 m leg minus 0.10 m


def test_ground_rising_into_the_toe_starts_stance_at_once():
    plant = HopperPlant(PlantParameters(motor_locked=True))
    events = plant.step(1e-3, 0.0, 0.1, 0.0)
    assert events[0].kind == "touchdown" and events[0].time == 0.0
    assert plant.outputs().spring_force > 0.0


def test_snapshot_and_restore_repeat_a_step_exactly():
    plant = HopperPlant(P)
    plant.step(0.13, 1.0, 0.0, 0.0)
    saved = plant.snapshot()
    first = (plant.step(0.02, -2.0, 0.0, 1e-4), plant.outputs())
    plant.restore(saved)
    second = (plant.step(0.02, -2.0, 0.0, 1e-4), plant.outputs())
    assert first == second


def test_cost_does_not_grow_with_the_step_length():
    # One step over 100 hops crosses 300 events: the work is per event, not per second.
    plant = HopperPlant(PlantParameters(motor_locked=True))
    events = plant.step(100 * 0.3663311753136025 + 0.05, 0.0, 0.0, 0.0)
    assert len(events) == 300
    assert plant.state.body_height == pytest.approx(0.2275 - 0.5 * 9.81 * 0.05**2, abs=1e-9)


@pytest.mark.parametrize(
    "name, value",
    [("step_size", -1e-3), ("step_size", math.nan), ("motor_torque", math.inf), ("ground_height", math.nan),
     ("ground_compliance", -1e-4)],
)
def test_invalid_step_inputs_are_refused(name, value):
    arguments = {"step_size": 1e-3, "motor_torque": 0.0, "ground_height": 0.0, "ground_compliance": 0.0, name: value}
    plant = HopperPlant(P)
    before = plant.snapshot()
    with pytest.raises(ValueError, match=name):
        plant.step(**arguments)
    assert plant.snapshot() == before


INVALID = [
    ("body_mass", 0.0), ("body_mass", -10.0), ("spring_stiffness", 0.0), ("spring_stiffness", -1.0),
    ("output_radius", 0.0), ("gear_ratio", -17.25), ("gear_ratio", 0.0), ("reflected_inertia", 0.0),
    ("reflected_inertia", -1.0), ("gravity", 0.0), ("spring_rest_length", 0.0), ("actuator_rest_length", -0.01),
    ("motor_torque_limit", -1.0), ("body_mass", math.nan), ("spring_stiffness", math.inf),
    ("initial_body_height", math.nan), ("initial_motor_angle", math.inf), ("body_mass", "10"),
    ("gravity", True),
]


@pytest.mark.parametrize("name, value", INVALID)
def test_invalid_parameters_name_the_parameter_and_value(name, value):
    with pytest.raises(ValueError) as error:
        PlantParameters(**{name: value})
    assert name in str(error.value)
    assert repr(value if not isinstance(value, float) else float(value)) in str(error.value)


def test_motor_locked_must_be_a_bool():
    with pytest.raises(ValueError, match="motor_locked"):
        PlantParameters(motor_locked=1)


def test_defaults_and_derived_quantities():
    assert P.rotor_inertia == pytest.approx(1.0 / 17.25**2)
    assert P.transmission == pytest.approx(0.4 / 17.25)
    assert P.leg_rest_length == pytest.approx(0.15)
    assert np.isclose(HopperPlant(P).outputs().mechanical_energy, 10 * 9.81 * 0.2275)


@pytest.mark.parametrize("compliance", [0.0, 1e-4])
def test_with_the_motor_free_every_output_is_consistent_with_the_state(compliance):
    """Outputs checked against the state they come from, in stance with the motor moving (the
    motor term of the deflection rate is invisible with the motor locked)."""
    start = PlantState(0.0, 0.14, -0.8, 0.05, 30.0, True)  # the motor spinning fast

    def outputs_after(duration):
        plant = HopperPlant(P)
        plant.reset(start, 0.0, compliance)
        if duration:
            plant.step(duration, 3.0, 0.0, compliance)
        return plant.outputs(), plant.state

    now, state = outputs_after(0.0)
    k_e = 1.0 / (1.0 / P.spring_stiffness + compliance)
    overlap = 0.0 + P.actuator_rest_length + P.spring_rest_length - state.body_height + P.transmission * state.motor_angle
    assert now.spring_force == pytest.approx(k_e * overlap, rel=1e-12)
    assert now.spring_deflection == pytest.approx(now.spring_force / P.spring_stiffness, rel=1e-12)
    # The rate is the derivative of the deflection along the exact solution (central difference).
    delta = 1e-6
    ahead, _ = outputs_after(delta)
    behind_plant = HopperPlant(P)
    behind_plant.reset(PlantState(0.0, *integrate([0.14, -0.8, 0.05, 30.0], 3.0, 0.0, compliance, -delta, True), True),
                       0.0, compliance)
    behind = behind_plant.outputs()
    numeric = (ahead.spring_deflection - behind.spring_deflection) / (2 * delta)
    expected = k_e / P.spring_stiffness * (-state.body_velocity + P.transmission * state.motor_velocity)
    assert now.spring_deflection_rate == pytest.approx(expected, rel=1e-12)
    assert now.spring_deflection_rate == pytest.approx(numeric, rel=1e-6)
    assert abs(P.transmission * state.motor_velocity) > 0.5 * abs(state.body_velocity)  # the motor term matters
    assert now.spring_power == pytest.approx(now.spring_force * now.spring_deflection_rate, rel=1e-12)
    after, moved = outputs_after(2e-3)
    assert after.motor_power == pytest.approx(3.0 * moved.motor_velocity, rel=1e-12)
    assert after.applied_motor_torque == 3.0
    assert after.actuator_length == pytest.approx(P.actuator_rest_length + P.transmission * moved.motor_angle, rel=1e-12)
    assert moved.motor_angle > 0.05 and not after.actuator_out_of_travel and not after.body_below_ground


def test_the_validity_flags_say_when_the_actuator_leaves_its_travel_and_the_body_sinks():
    plant = HopperPlant(P)
    plant.reset(PlantState(0.0, 0.2275, 0.0, -2.2, 0.0, False), 0.0, 0.0)  # actuator at 0.05 - 0.051 m
    assert plant.outputs().actuator_out_of_travel and plant.outputs().actuator_length < 0.0
    extended = P.actuator_max_length + 0.001
    plant.reset(PlantState(0.0, 0.2275, 0.0, (extended - P.actuator_rest_length) / P.transmission, 0.0, False), 0.0, 0.0)
    assert plant.outputs().actuator_out_of_travel
    plant.reset(PlantState(0.0, 0.2275, 0.0, 0.0, 0.0, False), 0.0, 0.0)
    assert not plant.outputs().actuator_out_of_travel
    plant.reset(PlantState(0.0, -0.01, 0.0, 0.0, 0.0, True), 0.0, 0.0)
    assert plant.outputs().body_below_ground


def test_motor_work_is_the_energy_the_motor_put_in():
    """With the motor free, the only energy that enters is the motor's: over any run the
    mechanical energy grows by exactly the motor work (docs/physics.md: power tau_a theta'). A run of
    hops with a different held torque each step, from a motor angle away from 0."""
    rng = np.random.default_rng(3)
    plant = HopperPlant(P)
    plant.reset(PlantState(0.0, 0.2275, 0.0, 0.3, 0.0, False), 0.0, 0.0)
    start_energy, start_work = plant.outputs().mechanical_energy, plant.state.motor_work
    assert start_work == 0.0
    kinds = []
    for torque in rng.uniform(-3.0, 3.0, 600):
        before = plant.state
        kinds += [e.kind for e in plant.step(1e-3, float(torque), 0.0, 0.0)]
        # Over one held-torque step the work is exactly tau * delta theta.
        assert plant.state.motor_work - before.motor_work == pytest.approx(
            float(torque) * (plant.state.motor_angle - before.motor_angle), rel=1e-9, abs=1e-15)
    assert {"touchdown", "liftoff"} <= set(kinds)
    gained = plant.outputs().mechanical_energy - start_energy
    assert abs(plant.state.motor_work) > 0.1  # the motor did work, so the check below means something
    assert gained == pytest.approx(plant.state.motor_work, abs=1e-9)


def test_stance_peak_force_is_the_analytic_peak_at_any_step():
    for step in (1e-2, 1e-3):
        plant = HopperPlant(PlantParameters(motor_locked=True))
        peaks = []
        for _ in range(round(0.3 / step)):
            plant.step(step, 0.0, 0.0, 0.0)
            peaks.append(plant.outputs().stance_peak_force)
        assert max(peaks) == pytest.approx(500.19278779903533, abs=1e-9)


def test_a_nominal_hop_never_flags_the_spring_as_bottomed():
    plant = HopperPlant(PlantParameters(motor_locked=True))
    for _ in range(400):
        plant.step(1e-3, 0.0, 0.0, 0.0)
        assert not plant.outputs().spring_bottomed


def test_ground_falling_away_from_a_loaded_toe_is_a_liftoff_at_once():
    plant = HopperPlant(P)
    plant.reset(PlantState(0.0, 0.14, -0.8, 0.0, 0.0, True), 0.0, 0.0)
    events = plant.step(1e-3, 0.0, -0.1, 0.0)
    assert [(e.kind, e.time) for e in events[:1]] == [("liftoff", 0.0)]
    assert plant.outputs().spring_force == 0.0 and not plant.state.in_contact


@pytest.mark.parametrize(
    "name, value, message",
    [("step_size", -1e-3, "HopperPlant.step.step_size must be >= 0, got -0.001"),
     ("motor_torque", math.inf, "HopperPlant.step.motor_torque must be finite, got inf"),
     ("ground_height", "0", "HopperPlant.step.ground_height must be a real number, got '0'"),
     ("ground_compliance", -1e-4, "HopperPlant.step.ground_compliance must be >= 0, got -0.0001")],
)
def test_invalid_step_inputs_are_named_with_their_value(name, value, message):
    arguments = {"step_size": 1e-3, "motor_torque": 0.0, "ground_height": 0.0, "ground_compliance": 0.0, name: value}
    with pytest.raises(ValueError) as error:
        HopperPlant(P).step(**arguments)
    assert str(error.value) == message


def test_a_step_with_more_events_than_a_motion_can_have_fails_instead_of_filling_memory(monkeypatch):
    # Half a second holds a touchdown, a liftoff, an apex and a touchdown: past a limit of 2 the step
    # fails, naming the step and the last event (the real limit is 1000: a body kilometres up
    # bouncing on a bottomed spring at round-off lengths found it, collecting events for gigabytes).
    import plant.hopper

    monkeypatch.setattr(plant.hopper, "_MAX_EVENTS_PER_STEP", 2)
    hopper = HopperPlant(PlantParameters(motor_locked=True))
    with pytest.raises(RuntimeError, match=r"more than 2 events in the step from t = 0.0 s \(the last: apex at t = "):
        hopper.step(0.5, motor_torque=0.0, ground_height=0.0, ground_compliance=0.0)
    monkeypatch.setattr(plant.hopper, "_MAX_EVENTS_PER_STEP", 1000)
    assert [e.kind for e in HopperPlant(PlantParameters(motor_locked=True)).step(0.5, 0.0, 0.0, 0.0)] == ["touchdown", "liftoff", "apex", "touchdown"]
