"""The exact stepper under the sampled controller: the coupling error and its convergence.

With the torque held over a step, the only error left is the coupling's. Undisturbed, the
controlled hopper leaves the passive trajectory only in the step in which touchdown falls
(the command sampled in flight is 0 while the spring already loads the motor) and through the
zero-order hold in stance; both vanish with the step.
"""

import numpy as np
import pytest
from support.physics_loop import run_sampled

from controller import ForceControllerParameters, NominalHopper
from cosim.analysis.reference import simulate_reference
from ground import scenario
from plant import PlantParameters

NOMINAL = NominalHopper()
T = NOMINAL.period


def test_identical_to_passive_until_the_touchdown_step():
    h = 1e-3
    n = int(NOMINAL.fall_time / h)  # the last sample before touchdown
    passive = run_sampled(PlantParameters(motor_locked=True), scenario("undisturbed"), None, h, n + 3)
    force = run_sampled(PlantParameters(), scenario("undisturbed"), ForceControllerParameters(), h, n + 3)
    before = slice(0, n + 1)
    assert np.array_equal(force["body_height"][before], passive["body_height"][before])
    assert np.all(force["motor_angle"][before] == 0.0)
    # In the touchdown step the held command is 0 while the spring pushes on the motor.
    assert force["motor_torque"][n] == 0.0
    assert force["motor_angle"][n + 1] < 0.0


def test_difference_from_passive_shrinks_with_the_step():
    # Touchdown at the middle of a step for every h, so the touchdown-step share is comparable.
    errors, steps = [], []
    for periods_in_fall in (31.5, 63.5, 127.5, 255.5):
        h = NOMINAL.fall_time / periods_in_fall
        steps.append(h)
        n = int(T / h)
        passive = run_sampled(PlantParameters(motor_locked=True), scenario("undisturbed"), None, h, n)
        force = run_sampled(PlantParameters(), scenario("undisturbed"), ForceControllerParameters(), h, n)
        errors.append(np.abs(force["body_height"] - passive["body_height"]).max())
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    # The zero-order hold makes the error first order in h: the held compensation torque lags
    # the spring force by h/2 on average, and the force loop corrects the resulting drift. At
    # coarse steps the discrete loop is further from its continuous limit, which lowers the
    # observed order (0.88 at the first halving with the default 12 Hz loop); between the two
    # finest steps it must be within 20 % of 1.
    order = np.log(errors[-2] / errors[-1]) / np.log(steps[-2] / steps[-1])
    assert 0.8 < order < 1.2, (order, errors)
    # At h ~ 0.5 ms the controlled hopper stays within 0.5 mm of the passive one over a hop.
    assert errors[-1] < 5e-4


@pytest.mark.parametrize("name", ["undisturbed", "soft"])
def test_converges_to_the_monolithic_reference(name):
    # Over the first two hops (the undisturbed touchdown and the first soft stance). The third
    # undisturbed hop adds a part that is not monotone in h: where its touchdown falls inside
    # a step, and whether the sampled controller sees the nominal window close before or after
    # the actual liftoff, both change with h (see the sensitivity study).
    stop = 2 * T
    reference = simulate_reference(PlantParameters(), scenario(name), ForceControllerParameters(), stop)
    errors, steps = [], []
    for k in range(4):
        h = 5e-4 / 2**k
        steps.append(h)
        run = run_sampled(PlantParameters(), scenario(name), ForceControllerParameters(), h, int(round(stop / h)))
        inside = reference.time <= run["time"][-1]
        y = np.interp(reference.time[inside], run["time"], run["body_height"])
        errors.append(np.abs(y - reference["plant.body_height"][inside]).max())
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    orders = np.log(np.array(errors[:-1]) / errors[1:]) / np.log(2.0)
    assert np.all((orders > 0.8) & (orders < 1.5)), (orders, errors)
    assert errors[-1] < 3e-4
