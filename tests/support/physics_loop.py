"""A minimal in-process loop over the physics objects (no FMI): plant, ground, sampled controller.

It is the co-simulation in its simplest form (Gauss-Seidel: plant steps, then ground and
controller read its outputs at the new time) and lets the physics tests check the coupling
error without building anything.
"""

from __future__ import annotations

import numpy as np

from controller import ForceController, ForceControllerParameters
from ground import GroundModel, GroundSchedule
from plant import HopperPlant, PlantParameters


def run_sampled(
    plant_parameters: PlantParameters,
    schedule: GroundSchedule,
    controller_parameters: ForceControllerParameters | None,
    step_size: float,
    steps: int,
) -> dict[str, np.ndarray]:
    """Run ``steps`` steps of ``step_size`` [s]; returns sampled columns (time first)."""
    plant = HopperPlant(plant_parameters)
    ground = GroundModel(schedule)
    law = ForceController(controller_parameters) if controller_parameters is not None else None
    surface = ground.update(0.0, False, plant.outputs().toe_height)
    plant.reset(None, surface.height, surface.compliance)
    rows = []
    events = []
    torque = 0.0
    for n in range(steps + 1):
        t = n * step_size
        out = plant.outputs()
        surface = ground.update(t, out.in_contact, out.toe_height)
        if law is not None:
            torque = law(t, out.spring_deflection, out.spring_deflection_rate, out.motor_angle, out.motor_velocity).motor_torque
        rows.append((t, out.body_height, out.body_velocity, out.motor_angle, out.motor_velocity, out.spring_force,
                     out.mechanical_energy, out.motor_work, torque))
        if n < steps:
            events += plant.step(step_size, torque, surface.height, surface.compliance)
    data = np.array(rows)
    names = ("time", "body_height", "body_velocity", "motor_angle", "motor_velocity", "spring_force",
             "mechanical_energy", "motor_work", "motor_torque")
    columns = {name: data[:, i] for i, name in enumerate(names)}
    columns["events"] = events
    return columns


def run_predictive(
    plant_parameters: PlantParameters,
    schedule: GroundSchedule,
    controller_parameters,
    step_size: float,
    steps: int,
    late: bool = False,
) -> dict[str, np.ndarray]:
    """:func:`run_sampled` with the predictive law (``PredictiveControllerParameters``): the law
    reads the plant's outputs at each point and is advanced after the plant's step; with
    ``late``, as under Jacobi, it reads those of the previous point. Extra columns: the law's
    body estimates, its desired force, the plant's toe force peak so far."""
    from controller import PredictiveForceController

    plant = HopperPlant(plant_parameters)
    ground = GroundModel(schedule)
    law = PredictiveForceController(controller_parameters)
    surface = ground.update(0.0, False, plant.outputs().toe_height)
    plant.reset(None, surface.height, surface.compliance)
    rows, events, inputs = [], [], []
    previous = plant.outputs()
    for n in range(steps + 1):
        t = n * step_size
        out = plant.outputs()
        surface = ground.update(t, out.in_contact, out.toe_height)
        seen = previous if late else out
        previous = out
        measured = (seen.spring_deflection, seen.spring_deflection_rate, seen.motor_angle, seen.motor_velocity)
        command = law.evaluate(t, *measured)
        inputs.append((t, *measured))
        rows.append((t, out.body_height, out.body_velocity, out.motor_angle, out.motor_velocity, out.spring_force,
                     out.mechanical_energy, out.motor_work, command.motor_torque, command.body_height_estimate,
                     command.body_velocity_estimate, command.desired_force, command.series_stiffness_estimate,
                     out.stance_peak_force))
        if n < steps:
            events += plant.step(step_size, command.motor_torque, surface.height, surface.compliance)
            law.advance(t, step_size)
    data = np.array(rows)
    names = ("time", "body_height", "body_velocity", "motor_angle", "motor_velocity", "spring_force",
             "mechanical_energy", "motor_work", "motor_torque", "body_height_estimate", "body_velocity_estimate",
             "desired_force", "series_stiffness_estimate", "stance_peak_force")
    columns = {name: data[:, i] for i, name in enumerate(names)}
    columns["events"] = events
    columns["inputs"] = inputs
    return columns


def run_adaptive(
    plant_parameters: PlantParameters,
    schedule: GroundSchedule,
    controller_parameters,
    step_size: float,
    steps: int,
    sensor_parameters=None,
) -> dict[str, np.ndarray]:
    """:func:`run_sampled` with the adaptive law (``AdaptiveControllerParameters``), the
    measurements through :class:`plant.sensors.Sensors` when ``sensor_parameters`` is given.
    Extra columns: every estimate of the law (:class:`controller.AdaptiveOutput`), the
    measurements it read (``inputs``) and the plant's validity flags."""
    from controller import AdaptiveForceController, AdaptiveOutput
    from plant.sensors import Sensors

    plant = HopperPlant(plant_parameters)
    ground = GroundModel(schedule)
    law = AdaptiveForceController(controller_parameters)
    sensors = Sensors(sensor_parameters) if sensor_parameters is not None else None
    surface = ground.update(0.0, False, plant.outputs().toe_height)
    plant.reset(None, surface.height, surface.compliance)
    rows, inputs = [], []
    for n in range(steps + 1):
        t = n * step_size
        out = plant.outputs()
        surface = ground.update(t, out.in_contact, out.toe_height)
        true = (out.spring_deflection, out.spring_deflection_rate, out.motor_angle, out.motor_velocity)
        measured = sensors.sample(t, true) if sensors is not None else true
        command = law.evaluate(t, *measured)
        inputs.append((t, *measured))
        rows.append((t, out.body_height, out.body_velocity, float(out.in_contact), float(out.spring_bottomed),
                     float(out.actuator_out_of_travel), float(out.body_below_ground), *command))
        if n < steps:
            plant.step(step_size, command.motor_torque, surface.height, surface.compliance)
            law.advance(t, step_size)
    data = np.array(rows, dtype=float)
    names = ("time", "body_height", "body_velocity", "in_contact", "spring_bottomed", "actuator_out_of_travel",
             "body_below_ground", *AdaptiveOutput._fields)
    columns = {name: data[:, i] for i, name in enumerate(names)}
    columns["inputs"] = inputs
    columns["law"] = law
    return columns
