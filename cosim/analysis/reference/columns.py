"""The reference's result columns, named as the co-simulation's (``plant.*``, ``ground.*``,
``controller.*``), so the two compare column by column."""

from __future__ import annotations

import numpy as np

from cosim.analysis.reference.model import HopperOde, Mode
from plant import PlantParameters

__all__ = ["PLANT_COLUMNS", "GROUND_COLUMNS", "CONTROLLER_COLUMNS", "result_columns"]

PLANT_COLUMNS = (
    "body_height", "body_velocity", "motor_angle", "motor_velocity", "spring_deflection",
    "spring_deflection_rate", "spring_force", "toe_height", "in_contact", "applied_motor_torque",
    "motor_power", "spring_power", "spring_bottomed", "ground_deflection", "mechanical_energy", "motor_work",
    "actuator_length", "actuator_out_of_travel", "body_below_ground",
)
GROUND_COLUMNS = ("ground_height", "ground_compliance")
CONTROLLER_COLUMNS = ("motor_torque", "desired_force", "mode")



def result_columns(
    plant: PlantParameters, ode: HopperOde, time: np.ndarray, values: np.ndarray,
    modes: list[Mode],
) -> dict:
    """The result's columns from the solver's states and each sample's mode (docs/physics.md's
    outputs, computed again from the state as the FMUs compute theirs)."""
    law = ode.law
    k, rho = plant.spring_stiffness, plant.transmission
    rest = plant.actuator_rest_length + plant.spring_rest_length
    y, v, theta, omega, work = values.T
    height = np.array([mode.height for mode in modes])
    compliance = np.array([mode.compliance for mode in modes])
    contact = np.array([mode.contact for mode in modes])
    stiffness = 1.0 / (1.0 / k + compliance)
    overlap = height + rest - y + rho * theta
    force = np.where(contact, stiffness * np.maximum(overlap, 0.0), 0.0)
    rate = np.where(contact, stiffness / k * (-v + rho * omega), 0.0)
    deflection = force / k
    columns = {}
    if ode.sampled:
        held = np.array([mode.held for mode in modes])
        torque = np.clip(held, -plant.motor_torque_limit, plant.motor_torque_limit)
        desired = np.array([mode.desired for mode in modes])
        control = np.array([float(mode.control) for mode in modes])
        power = torque * omega
    elif law is None:
        torque = rho * force
        power = np.zeros_like(force)
    else:
        torque = np.empty_like(force)
        desired = np.empty_like(force)
        control = np.empty_like(force)
        for i, (t, mode) in enumerate(zip(time, modes)):
            target, target_rate = ode.desired_force(mode, t)
            raw = law.torque(mode.control, target, target_rate, deflection[i], rate[i], theta[i], omega[i])
            torque[i] = law.clip(raw)
            desired[i] = max(target, 0.0)
            control[i] = mode.control
        power = torque * omega
    energy = 0.5 * plant.body_mass * v**2 + plant.body_mass * plant.gravity * y + 0.5 * plant.rotor_inertia * omega**2
    energy += 0.5 * force * deflection + 0.5 * force**2 * compliance
    plant_values = {
        "body_height": y, "body_velocity": v, "motor_angle": theta, "motor_velocity": omega,
        "spring_deflection": deflection, "spring_deflection_rate": rate, "spring_force": force,
        "toe_height": np.where(contact, height - force * compliance, height - overlap),
        "in_contact": contact.astype(float), "applied_motor_torque": torque, "motor_power": power,
        "spring_power": force * rate, "spring_bottomed": (deflection >= plant.spring_rest_length).astype(float),
        "ground_deflection": force * compliance, "mechanical_energy": energy, "motor_work": work,
        "actuator_length": plant.actuator_rest_length + rho * theta,
        "actuator_out_of_travel": ((plant.actuator_rest_length + rho * theta < 0.0)
                                   | (plant.actuator_rest_length + rho * theta > plant.actuator_max_length)).astype(float),
        "body_below_ground": (y < height).astype(float),
    }
    for name in PLANT_COLUMNS:
        columns[f"plant.{name}"] = plant_values[name]
    columns["ground.ground_height"] = height
    columns["ground.ground_compliance"] = compliance
    if ode.sampled:
        columns["controller.motor_torque"] = held
        columns["controller.desired_force"] = desired
        columns["controller.mode"] = control
    elif law is not None:
        columns["controller.motor_torque"] = torque
        columns["controller.desired_force"] = desired
        columns["controller.mode"] = control
    return columns
