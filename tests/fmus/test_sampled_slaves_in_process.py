"""The Sensors, predictive and adaptive adapters exercised in process, in a loop with the plant.

Their built FMUs are tested through fmpy and the master elsewhere; here the FMI 2 classes the
build writes are made from the adapters and stepped directly against the exact plant: a state
saved, the loop run on, the state restored and the loop run again gives every output and counter
again, bit for bit; the Sensors class samples as the sensor model does; a non-finite input is a
refused step that changes nothing.
"""

import math

import pytest
from support.adapter_slaves import initialized

from fmus.adapters import adaptive_controller_fmu, hopper_fmi2, predictive_controller_fmu, sensors_fmu
from plant import HopperPlant as Plant
from plant import PlantParameters
from plant.sensors import CHANNELS, SensorParameters
from plant.sensors import Sensors as SensorModel

Sensors = hopper_fmi2.fmu_class(sensors_fmu.Sensors)
Predictive = hopper_fmi2.fmu_class(predictive_controller_fmu.PredictiveController)
Adaptive = hopper_fmi2.fmu_class(adaptive_controller_fmu.AdaptiveController)
STEP = 1e-3


def every_output(slave) -> dict:
    return {v.name: v.getter() for v in slave.vars.values() if v.causality.name == "output"}


class Loop:
    """The plant and a controller slave, Gauss-Seidel: the plant steps, then the controller
    reads the plant's measurements at the step's end and steps."""

    def __init__(self, controller):
        self.plant, self.controller, self.time = Plant(PlantParameters(motor_locked=False)), controller, 0.0

    def step(self) -> dict:
        self.plant.step(STEP, every_output(self.controller)["motor_torque"], 0.0, 0.0)
        out = self.plant.outputs()
        for name in CHANNELS:
            setattr(self.controller, name, getattr(out, name))
        assert self.controller.do_step(self.time, STEP)
        self.time += STEP
        return every_output(self.controller)

    def save(self):
        return self.plant.snapshot(), self.controller._get_fmu_state(), self.time

    def restore(self, saved) -> None:
        self.plant.restore(saved[0])
        self.controller._set_fmu_state(saved[1])
        self.time = saved[2]


@pytest.mark.parametrize("slave_class", [Predictive, Adaptive])
def test_a_controllers_state_restored_gives_the_same_run_again_through_a_touchdown(slave_class):
    loop = Loop(initialized(slave_class))
    for _ in range(100):
        loop.step()
    saved, at_save = loop.save(), every_output(loop.controller)
    first = [loop.step() for _ in range(150)]  # through the first touchdown, about 0.2 s
    assert first[0]["mode"] != first[-1]["mode"] or first[-1]["motor_torque"] != first[0]["motor_torque"]
    loop.restore(saved)
    assert every_output(loop.controller) == at_save  # read before any step: the outputs of the saved instant
    again = [loop.step() for _ in range(150)]
    assert again == first


@pytest.mark.parametrize("slave_class", [Predictive, Adaptive])
def test_a_step_of_no_length_is_refused(slave_class):
    assert initialized(slave_class).do_step(0.0, 0.0) is False


@pytest.mark.parametrize("slave_class", [Predictive, Adaptive])
def test_a_non_finite_measurement_is_a_refused_step_that_changes_nothing(slave_class):
    loop = Loop(initialized(slave_class))
    for _ in range(50):
        loop.step()
    before, measured = every_output(loop.controller), loop.controller.spring_deflection
    loop.controller.spring_deflection = math.nan
    assert loop.controller.do_step(loop.time, STEP) is False
    refused = every_output(loop.controller)
    assert math.isnan(refused["motor_torque"])  # no number from a non-finite input: no torque, no force, flight mode
    assert (refused["desired_force"], refused["mode"]) == (0.0, 0)
    loop.controller.spring_deflection = measured  # the measurement back: as if the refused step had not been
    assert every_output(loop.controller) == before


@pytest.mark.parametrize("rates_from_positions", [False, True])
def test_the_sensors_class_samples_as_the_sensor_model_does(rates_from_positions):
    # With rates from positions, each rate is the difference of two samples over their times.
    settings = {"rates_from_positions": rates_from_positions,
                "seed": 7, "spring_deflection_offset": 1e-4, "spring_deflection_noise": 5e-5, "spring_deflection_rate_resolution": 1e-3,
                "motor_velocity_gain_error": 0.02, "spring_deflection_rate_delay": 2, "encoder_counts": 4096}
    slave = initialized(Sensors, **settings)
    values = {name: (settings.get(f"{name}_offset", 0.0), settings.get(f"{name}_gain_error", 0.0),
                     settings.get(f"{name}_noise", 0.0), settings.get(f"{name}_resolution", 0.0), settings.get(f"{name}_delay", 0))
              for name in CHANNELS}
    from plant.sensors import ChannelErrors

    model = SensorModel(SensorParameters({n: ChannelErrors(*v) for n, v in values.items()}, 7, 4096, rates_from_positions))
    plant = Plant(PlantParameters())
    true = plant.outputs()
    for name in CHANNELS:
        setattr(slave, name, getattr(true, name))
    before_any_step = every_output(slave)  # the start's sample, shown before the first step
    measured = [model.sample(0.0, tuple(getattr(true, n) for n in CHANNELS))]
    assert tuple(before_any_step[f"measured_{c}"] for c in CHANNELS) == tuple(measured[0])
    assert before_any_step["sample_count"] == 1
    saved = None
    for n in range(200):
        plant.step(STEP, 0.0, 0.0, 0.0)
        true = plant.outputs()
        for name in CHANNELS:
            setattr(slave, name, getattr(true, name))
        assert slave.do_step(n * STEP, STEP)
        measured.append(model.sample(n * STEP + STEP, tuple(getattr(true, c) for c in CHANNELS)))  # the slave's step end
        out = every_output(slave)
        assert tuple(out[f"measured_{c}"] for c in CHANNELS) == tuple(measured[-1]) and out["sample_count"] == n + 2
        if n == 99:
            saved, at = slave._get_fmu_state(), out
    slave._set_fmu_state(saved)
    assert every_output(slave) == at  # the held sample and its count come back with the state
    slave.spring_deflection = math.inf
    assert slave.do_step(0.1, STEP) is False and every_output(slave) == at
    assert slave.log_queue[-1].msg.endswith(": invalid input, step refused: spring_deflection = inf"), slave.log_queue[-1].msg


def test_the_sensors_refuse_a_step_longer_than_their_sample_period_and_hold_between_samples():
    slave = initialized(Sensors, sample_period=2e-3)
    assert slave.do_step(0.0, 3e-3) is False
    counts = []
    for n in range(6):
        slave.spring_deflection = 1e-3 * (n + 1)
        assert slave.do_step(n * STEP, STEP)
        counts.append((every_output(slave)["sample_count"], every_output(slave)["measured_spring_deflection"]))
    # The start's sample is of the inputs given before the first step; then one every 2 ms, held.
    assert counts == [(1, 1e-3), (2, 2e-3), (2, 2e-3), (3, 4e-3), (3, 4e-3), (4, 6e-3)]


@pytest.mark.parametrize("slave_class", [Predictive, Adaptive])
def test_a_step_commits_the_sample_read_at_its_start_not_inputs_set_after_it(slave_class):
    """A Gauss-Seidel master reads the controller's outputs at t, steps the plant and sets the
    controller's inputs of t + h before the controller's step from t: that step must commit the
    sample it was read at, as if the inputs had not been set again."""
    asked, plain = Loop(initialized(slave_class)), Loop(initialized(slave_class))
    for _ in range(120):  # into the stance, where the measurements move the law's memory
        asked.step(), plain.step()
    for loop in (asked, plain):
        every_output(loop.controller)
    asked.controller.spring_deflection += 1e-3  # the next point's measurement, set before the step
    assert asked.controller.do_step(asked.time, STEP) and plain.controller.do_step(plain.time, STEP)
    asked.time = plain.time = plain.time + STEP
    asked.controller.spring_deflection = plain.controller.spring_deflection
    assert every_output(asked.controller) == every_output(plain.controller)
