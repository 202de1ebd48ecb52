"""What every controller here believes about the hopper: the nominal-model parameters.

Both laws (:mod:`controller.force`, :mod:`controller.predictive`) carry the same record of the
hopper they were designed for, with the plant's names and defaults. It is the controller's own
belief, so a mismatch with the plant is a modelling choice, not a bug.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .nominal import NominalHopper

__all__ = ["NominalModelParameters", "check_numbers"]

_POSITIVE = (
    "body_mass", "gravity", "spring_stiffness", "spring_rest_length", "initial_body_height",
    "output_radius", "gear_ratio", "reflected_inertia",
)
_NON_NEGATIVE = ("actuator_rest_length", "motor_torque_limit")


def check_numbers(record, positive: tuple[str, ...] = (), non_negative: tuple[str, ...] = (), integers: tuple[str, ...] = ()) -> None:
    """Make every field of the frozen dataclass ``record`` a finite float (an int for ``integers``),
    or raise ``ValueError`` naming the class, the field and the value.

    Fields named in ``positive`` must be > 0, in ``non_negative`` >= 0; the nominal-model
    fields are checked whatever is passed.
    """
    owner = type(record).__name__
    for f in fields(record):
        value = getattr(record, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{owner}.{f.name} must be a finite number, got {value!r}")
        if f.name in _POSITIVE + positive and value <= 0.0:
            raise ValueError(f"{owner}.{f.name} must be > 0, got {value!r}")
        if f.name in _NON_NEGATIVE + non_negative and value < 0.0:
            raise ValueError(f"{owner}.{f.name} must be >= 0, got {value!r}")
        if f.name in integers:
            if value != int(value):
                raise ValueError(f"{owner}.{f.name} must be a whole number, got {value!r}")
            object.__setattr__(record, f.name, int(value))
        else:
            object.__setattr__(record, f.name, float(value))


@dataclass(frozen=True)
class NominalModelParameters:
    """The nominal model of a controller (docs/physics.md section 1's names and defaults).

    Parameters
    ----------
    body_mass, gravity, spring_stiffness : float
        Nominal m [kg], g [m/s2], k [N/m] (k is also the force sensor's gain).
    spring_rest_length, actuator_rest_length : float
        l_s, l_a [m].
    initial_body_height : float
        Nominal apex y0 [m].
    initial_motor_angle : float
        theta0 [rad], the retract target.
    output_radius, gear_ratio : float
        r [m], G [1].
    reflected_inertia : float
        I [kg.m2].
    motor_torque_limit : float
        Saturation +-tau_lim [N.m].
    """

    body_mass: float = 10.0
    gravity: float = 9.81
    spring_stiffness: float = 1.0e4
    spring_rest_length: float = 0.10
    actuator_rest_length: float = 0.05
    initial_body_height: float = 0.2275
    initial_motor_angle: float = 0.0
    output_radius: float = 0.40
    gear_ratio: float = 17.25
    reflected_inertia: float = 1.0
    motor_torque_limit: float = 25.0

    def __post_init__(self) -> None:
        check_numbers(self)

    @property
    def rotor_inertia(self) -> float:
        """J = I / G**2 [kg.m2]."""
        return self.reflected_inertia / self.gear_ratio**2

    def nominal(self) -> NominalHopper:
        """The ideal passive hopper these parameters describe."""
        leg = self.spring_rest_length + self.actuator_rest_length + self.output_radius / self.gear_ratio * self.initial_motor_angle
        return NominalHopper(self.body_mass, self.gravity, self.spring_stiffness, leg, self.initial_body_height)
