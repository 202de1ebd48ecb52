"""Property-based checks of the exact stepper (hypothesis).

For any valid parameters the passive hopper conserves energy (the stepper is exact; the drift
bound is round-off, 1e-12 of the energy per step, with margin) and never pulls on the ground;
and one step or many over the same interval give the same state.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from plant import HopperPlant, PlantParameters

masses = st.floats(1.0, 50.0)
stiffnesses = st.floats(2e3, 1e5)
fall_heights = st.floats(0.005, 0.3)
compliances = st.one_of(st.just(0.0), st.floats(1e-6, 1e-3))
ground_heights = st.floats(-0.1, 0.0)


@settings(max_examples=60, deadline=None)
@given(masses, stiffnesses, fall_heights, compliances, ground_heights, st.floats(2e-4, 2e-2))
def test_passive_hopper_conserves_energy_and_never_pulls(mass, stiffness, fall, compliance, ground, step):
    parameters = PlantParameters(body_mass=mass, spring_stiffness=stiffness, initial_body_height=0.15 + ground + fall,
                                 motor_locked=True, spring_rest_length=1.0)  # a long spring: no bottoming
    plant = HopperPlant(parameters)
    plant.reset(None, ground, compliance)
    energy0 = plant.outputs().mechanical_energy
    steps = int(1.0 / step)
    worst = 0.0
    rest = parameters.actuator_rest_length + parameters.spring_rest_length
    for _ in range(steps):
        plant.step(step, 0.0, ground, compliance)
        out, state = plant.outputs(), plant.state
        # Never pulls, checked on the state rather than on the clamped force: in contact the leg
        # is compressed (liftoff is located where the overlap reaches 0, not after), in flight
        # it is not (touchdown is located where it starts); 1e-12 m of round-off allowed.
        overlap = ground + rest - state.body_height + parameters.transmission * state.motor_angle
        assert (overlap >= -1e-12) if state.in_contact else (overlap <= 1e-12), (state, overlap)
        worst = max(worst, abs(out.mechanical_energy - energy0))
    assert worst <= 1e-12 * abs(energy0) * steps + 1e-12


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.01, 0.6),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=40),
    st.floats(-30.0, 30.0),
    compliances,
    st.booleans(),
)
def test_one_step_or_many_give_the_same_state(interval, cuts, torque, compliance, locked):
    parameters = PlantParameters(motor_locked=locked)
    single = HopperPlant(parameters)
    single.step(interval, torque, 0.0, compliance)
    split = HopperPlant(parameters)
    points = sorted({0.0, interval, *(c * interval for c in cuts)})
    for a, b in zip(points, points[1:]):
        split.step(b - a, torque, 0.0, compliance)
    one, many = single.state, split.state
    scale = 1.0 + abs(one.motor_velocity)
    assert math.isclose(one.body_height, many.body_height, abs_tol=1e-9)
    assert math.isclose(one.body_velocity, many.body_velocity, abs_tol=1e-9)
    assert math.isclose(one.motor_angle, many.motor_angle, abs_tol=1e-9 * scale)
    assert math.isclose(one.motor_velocity, many.motor_velocity, abs_tol=1e-9 * scale)
    assert one.in_contact == many.in_contact
