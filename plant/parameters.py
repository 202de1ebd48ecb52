"""Parameters of the series-elastic hopper plant (docs/physics.md section 1).

All quantities are SI. Names match the FMU parameter names of the interface contract, so that
``PlantParameters(**fmu_parameters)`` is the whole mapping between the FMU and the physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["PlantParameters"]

# (name, rule) for every numeric field: "positive" means finite and > 0, "non_negative" finite
# and >= 0, "finite" any finite number. Kept as data so the error message and the docs agree.
_RULES = {
    "body_mass": "positive",
    "gravity": "positive",
    "spring_stiffness": "positive",
    "spring_rest_length": "positive",
    "actuator_rest_length": "non_negative",
    "reflected_inertia": "positive",
    "output_radius": "positive",
    "gear_ratio": "positive",
    "motor_torque_limit": "non_negative",
    "actuator_max_length": "positive",
    "initial_body_height": "finite",
    "initial_motor_angle": "finite",
}


def check_number(owner: str, name: str, value: object, rule: str) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``owner.name`` and the value.

    Parameters
    ----------
    owner : str
        What the number belongs to, for the message (for example ``"PlantParameters"``).
    name : str
        Name of the quantity.
    value : object
        The value to check; ``bool`` is refused because ``True`` is not a physical quantity.
    rule : {"positive", "non_negative", "finite"}
        The admissible range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{owner}.{name} must be finite, got {number!r}")
    if rule == "positive" and not number > 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {number!r}")
    if rule == "non_negative" and not number >= 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {number!r}")
    return number


@dataclass(frozen=True)
class PlantParameters:
    """Mechanical parameters of the hopper, validated on construction.

    Parameters
    ----------
    body_mass : float
        Body mass m [kg], all mass lumped at the centre of mass.
    gravity : float
        Gravitational acceleration g [m/s2], acting along -y.
    spring_stiffness : float
        Leg spring stiffness k [N/m].
    spring_rest_length : float
        Unstretched leg spring length l_s [m]; full compression ("bottoming") is x = l_s.
    actuator_rest_length : float
        Actuator length l_a at motor angle 0 [m].
    reflected_inertia : float
        Motor plus transmission inertia I reflected to the transmission output [kg.m2].
        **Reading** of the thesis's "I = 1 rad/(N.m.s2)": 1 kg.m2 at the output, so the rotor
        (motor-side) inertia is ``I / G**2`` (docs/physics.md section 1).
    output_radius : float
        Transmission output radius r [m].
    gear_ratio : float
        Transmission ratio G, motor : output [1].
    motor_torque_limit : float
        Symmetric motor-side torque limit tau_lim [N.m]; the plant clips the command to it.
    initial_body_height : float
        Body height y0 at t = 0 [m], at rest.
    initial_motor_angle : float
        Motor angle theta0 at t = 0 [rad].
    actuator_max_length : float
        Longest the actuator can be [m]; beyond it (or below zero length) the state is flagged
        as out of travel, not stopped. **Reading:** the thesis gives no travel; the default is
        twice the rest leg length, 0.3 m.
    motor_locked : bool
        Lock the motor (theta' = 0; it holds any torque): the passive spring-mass baseline.

    Raises
    ------
    ValueError
        If any number is not finite or outside its physical range; the message names the
        parameter and echoes the value.
    """

    body_mass: float = 10.0
    gravity: float = 9.81
    spring_stiffness: float = 1.0e4
    spring_rest_length: float = 0.10
    actuator_rest_length: float = 0.05
    reflected_inertia: float = 1.0
    output_radius: float = 0.40
    gear_ratio: float = 17.25
    motor_torque_limit: float = 25.0
    initial_body_height: float = 0.2275
    initial_motor_angle: float = 0.0
    actuator_max_length: float = 0.30
    motor_locked: bool = False

    def __post_init__(self) -> None:
        for name, rule in _RULES.items():
            object.__setattr__(self, name, check_number("PlantParameters", name, getattr(self, name), rule))
        if not isinstance(self.motor_locked, bool):
            raise ValueError(f"PlantParameters.motor_locked must be a bool, got {self.motor_locked!r}")

    @property
    def rotor_inertia(self) -> float:
        """Motor-side inertia J = I / G**2 [kg.m2]."""
        return self.reflected_inertia / self.gear_ratio**2

    @property
    def transmission(self) -> float:
        """Leg length per motor angle r / G [m/rad]."""
        return self.output_radius / self.gear_ratio

    @property
    def leg_rest_length(self) -> float:
        """Unloaded leg length at the initial motor angle, l_s + l_a(theta0) [m]."""
        return self.spring_rest_length + self.actuator_rest_length + self.transmission * self.initial_motor_angle

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of all parameters, in declaration order."""
        return tuple(f.name for f in fields(cls))
