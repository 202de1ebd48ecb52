"""The adaptive law's travel guard: the torques after which the motor can still stop the
actuator a margin inside its travel, braking at the torque limit.

The actuator's length is ``rest + rho theta`` (rho: metres of actuator per radian of motor). A
torque held over the next step h changes the motor's velocity by (tau - rho F) h / J; from
there the motor brakes at the torque limit, helped or hindered by the spring's torque rho F.
The highest velocity from which braking one hold late still stops within the room left,
room = r h + r**2 / (2 a), bounds the velocity after the hold, and so the torque over it.
"""

from __future__ import annotations

import math

__all__ = ["torque_bounds"]

# Below this share of the torque limit left for braking (a spring loaded near its bottom) the
# travel limit is computed as if this much were left: the motor cannot do better.
_LEAST_BRAKING_SHARE = 0.05


def torque_bounds(force: float, motor_angle: float, motor_velocity: float, rotor_inertia: float, hold: float, rho: float,
                  rest_length: float, max_length: float, margin: float, torque_limit: float) -> tuple[float, float]:
    """Lowest and highest torque [N.m] after which the motor can still stop the actuator
    ``margin`` [m] inside its travel [0, ``max_length``], braking at ``torque_limit`` [N.m] from
    one hold of ``hold`` [s] on.

    Parameters
    ----------
    force : float
        The spring's force [N] (it shortens the actuator).
    motor_angle, motor_velocity : float
        The motor's angle [rad] and velocity [rad/s].
    rotor_inertia : float
        The rotor's inertia [kg.m2].
    hold : float
        The step the torque is held over [s].
    rho : float
        Actuator length per motor angle [m/rad].
    rest_length : float
        The actuator's length at a motor angle of zero [m].
    """
    length = rest_length + rho * motor_angle
    spring = rho * force  # the spring's torque on the motor, shortening the actuator [N.m]

    def fastest(room: float, torque: float) -> float:
        # The actuator rate [m/s] from which braking with ``torque`` one hold late stops
        # within ``room``: room = r h + r**2 / (2 a).
        braking = rho * max(torque, _LEAST_BRAKING_SHARE * torque_limit) / rotor_inertia  # [m/s2]
        return braking * (math.sqrt(hold * hold + 2.0 * max(room, 0.0) / braking) - hold)

    # Shortening is braked by the motor against the spring, lengthening by both.
    longest = fastest(max_length - margin - length, torque_limit + spring) / rho
    shortest = -fastest(length - margin, torque_limit - spring) / rho
    # theta'(h) = theta' + (tau - rho F) h / J for the motor velocity after the hold.
    return (rotor_inertia * (shortest - motor_velocity) / hold + spring,
            rotor_inertia * (longest - motor_velocity) / hold + spring)
