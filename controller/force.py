"""The thesis's force controller as a sampled law (docs/physics.md section 3).

Motor torque (motor side) ``tau = tau_compensate + tau_error + tau_retract``, saturated:

- ``tau_compensate = (r/G) F_m`` cancels the spring torque on the motor (F_m = k x measured);
- force mode (F_d > 0 or F_m > 0): ``tau_error = Kp e + Kd e'`` with the motor-angle error
  ``e = (G/r)(F_d - F_m)/k`` that would correct the spring deflection;
- flight mode (F_d = 0 and F_m = 0): ``tau_retract = Kp_r (theta0 - theta) - Kd_r theta'`` alone.

The law is memoryless: the output at time t is a function of t and the measurements at t.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from .gains import DEFAULT_FORCE_BANDWIDTH_HZ, DEFAULT_RETRACT_BANDWIDTH_HZ, critically_damped_gains
from .model import NominalModelParameters, check_numbers

__all__ = ["ForceControllerParameters", "ForceController", "ControlOutput", "FLIGHT_MODE", "FORCE_MODE"]

FLIGHT_MODE = 0
FORCE_MODE = 1

_DEFAULT_ROTOR_INERTIA = 1.0 / 17.25**2
_DEFAULT_FORCE_KP, _DEFAULT_FORCE_KD = critically_damped_gains(_DEFAULT_ROTOR_INERTIA, DEFAULT_FORCE_BANDWIDTH_HZ)
_DEFAULT_RETRACT_KP, _DEFAULT_RETRACT_KD = critically_damped_gains(_DEFAULT_ROTOR_INERTIA, DEFAULT_RETRACT_BANDWIDTH_HZ)

_NON_NEGATIVE = ("force_kp", "force_kd", "retract_kp", "retract_kd")


class ControlOutput(NamedTuple):
    """What the law returns for one sample.

    Attributes
    ----------
    motor_torque : float
        Saturated motor torque command [N.m].
    desired_force : float
        F_d(t) [N].
    mode : int
        ``FORCE_MODE`` (1) or ``FLIGHT_MODE`` (0).
    """

    motor_torque: float
    desired_force: float
    mode: int


@dataclass(frozen=True)
class ForceControllerParameters(NominalModelParameters):
    """Nominal-model parameters (:class:`~controller.model.NominalModelParameters`: m, g, k, l_s,
    l_a, y0, theta0, r, G, I, tau_lim) and the gains of the force controller.

    Parameters
    ----------
    force_kp, force_kd : float
        Force-mode PD gains, motor side [N.m/rad], [N.m.s/rad].
    retract_kp, retract_kd : float
        Flight-mode retract PD gains [N.m/rad], [N.m.s/rad].

    Notes
    -----
    ``reflected_inertia`` serves :meth:`with_bandwidths` only: the gains are explicit.
    """

    force_kp: float = _DEFAULT_FORCE_KP
    force_kd: float = _DEFAULT_FORCE_KD
    retract_kp: float = _DEFAULT_RETRACT_KP
    retract_kd: float = _DEFAULT_RETRACT_KD

    def __post_init__(self) -> None:
        check_numbers(self, non_negative=_NON_NEGATIVE)

    def with_bandwidths(self, force_hz: float, retract_hz: float) -> ForceControllerParameters:
        """A copy with critically damped gains for the given bandwidths [Hz] on J."""
        from dataclasses import replace

        kp, kd = critically_damped_gains(self.rotor_inertia, force_hz)
        rkp, rkd = critically_damped_gains(self.rotor_inertia, retract_hz)
        return replace(self, force_kp=kp, force_kd=kd, retract_kp=rkp, retract_kd=rkd)


class ForceController:
    """The sampled force-control law.

    Parameters
    ----------
    parameters : ForceControllerParameters, optional
        Defaults are the project's (docs/physics.md plus the default bandwidths).
    """

    def __init__(self, parameters: ForceControllerParameters | None = None) -> None:
        self.parameters = p = parameters if parameters is not None else ForceControllerParameters()
        self.nominal = p.nominal()
        self._rho = p.output_radius / p.gear_ratio
        # e = (G/r)(F_d - F_m)/k: motor angle per newton of force error.
        self._angle_per_force = 1.0 / (self._rho * p.spring_stiffness)

    def torque_law(
        self, mode: int, desired_force: float, desired_force_rate: float, spring_deflection: float,
        spring_deflection_rate: float, motor_angle: float, motor_velocity: float,
    ) -> float:
        """The unsaturated torque [N.m] of ``mode`` for a given desired force [N] and its rate
        [N/s], deflection x [m] and rate x' [m/s], motor angle [rad] and velocity [rad/s]."""
        p = self.parameters
        if mode == FORCE_MODE:
            measured = p.spring_stiffness * spring_deflection
            error = self._angle_per_force * (desired_force - measured)
            error_rate = self._angle_per_force * (desired_force_rate - p.spring_stiffness * spring_deflection_rate)
            return self._rho * measured + p.force_kp * error + p.force_kd * error_rate
        return p.retract_kp * (p.initial_motor_angle - motor_angle) - p.retract_kd * motor_velocity

    def saturate(self, torque: float) -> float:
        """Clip a torque to +-motor_torque_limit [N.m]."""
        limit = self.parameters.motor_torque_limit
        return min(max(torque, -limit), limit)

    def __call__(
        self, time: float, spring_deflection: float, spring_deflection_rate: float, motor_angle: float, motor_velocity: float
    ) -> ControlOutput:
        """Torque command for the measurements at ``time``.

        Parameters
        ----------
        time : float
            [s], on the undisturbed clock that started at t = 0.
        spring_deflection, spring_deflection_rate : float
            x [m], x' [m/s] (the force sensor: F_m = k x).
        motor_angle, motor_velocity : float
            theta [rad], theta' [rad/s].

        Returns
        -------
        ControlOutput
        """
        nominal = self.nominal
        desired = nominal.desired_force(time)
        mode = FORCE_MODE if desired > 0.0 or spring_deflection > 0.0 else FLIGHT_MODE
        rate = nominal.desired_force_rate(time) if mode == FORCE_MODE else 0.0
        torque = self.torque_law(mode, desired, rate, spring_deflection, spring_deflection_rate, motor_angle, motor_velocity)
        return ControlOutput(self.saturate(torque), desired, mode)
