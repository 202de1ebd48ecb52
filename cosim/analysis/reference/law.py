"""The thesis's continuous force controller and its nominal profile, written out again from
docs/physics.md sections 2 and 3 for the reference alone.

The reference is a check of the controller package, so it must not run that package's code: it
takes only the parameter values from :class:`controller.ForceControllerParameters` (a frozen
record of numbers) and computes the profile and the law here. A test runs the reference with the
controller package's law and profile disabled.
"""

from __future__ import annotations

import math

from controller import ForceControllerParameters

__all__ = ["FLIGHT", "FORCE", "NominalProfile", "ThesisLaw"]

# The controller's ``mode`` output as the interface contract numbers it.
FLIGHT = 0
FORCE = 1


class NominalProfile:
    """The ideal passive hopper of docs/physics.md section 2, in closed form.

    Parameters
    ----------
    p : ForceControllerParameters
        The controller's nominal model (m, g, k, leg geometry, apex y0).
    """

    def __init__(self, p: ForceControllerParameters) -> None:
        leg = p.spring_rest_length + p.actuator_rest_length + p.output_radius / p.gear_ratio * p.initial_motor_angle
        fall_height = p.initial_body_height - leg
        self.k = p.spring_stiffness
        self.w = math.sqrt(p.spring_stiffness / p.body_mass)  # [rad/s]
        self.fall = math.sqrt(2.0 * fall_height / p.gravity)  # t_f [s]
        speed = p.gravity * self.fall  # touchdown speed v [m/s]
        self.x_static = p.gravity / self.w**2  # [m]
        self.amplitude = math.hypot(self.x_static, speed / self.w)  # A [m]
        self.phi = math.atan2(self.x_static, speed / self.w)  # [rad]
        self.stance = (math.pi + 2.0 * self.phi) / self.w  # t_s [s]
        self.period = 2.0 * self.fall + self.stance  # T [s]

    def touchdown(self, hop: int) -> float:
        """Nominal touchdown of hop ``hop`` (1 = the first) [s]."""
        return (hop - 1) * self.period + self.fall

    def window_start(self, t: float) -> float | None:
        """Nominal touchdown of the stance window holding ``t`` (open interval) [s], else None."""
        start = self.touchdown(int(t // self.period) + 1)
        return start if start < t < start + self.stance else None

    def force(self, s: float) -> float:
        """F*(s) = k (x_st + A sin(w s - phi)), ``s`` after the nominal touchdown [N]."""
        return self.k * (self.x_static + self.amplitude * math.sin(self.w * s - self.phi))

    def force_rate(self, s: float) -> float:
        """dF*/ds [N/s]."""
        return self.k * self.amplitude * self.w * math.cos(self.w * s - self.phi)


class ThesisLaw:
    """tau = (r/G) F_m + Kp e + Kd e' in force mode, Kp_r (theta0 - theta) - Kd_r theta' in
    flight, clipped at +-tau_lim (docs/physics.md section 3).

    Parameters
    ----------
    p : ForceControllerParameters
        Gains, nominal model and torque limit.
    """

    def __init__(self, p: ForceControllerParameters) -> None:
        self.k, self.rho = p.spring_stiffness, p.output_radius / p.gear_ratio
        self.kp, self.kd = p.force_kp, p.force_kd
        self.retract_kp, self.retract_kd, self.theta0 = p.retract_kp, p.retract_kd, p.initial_motor_angle
        self.limit = p.motor_torque_limit
        self.nominal = NominalProfile(p)

    def torque(self, control: int, desired: float, desired_rate: float, x: float, xdot: float,
               theta: float, omega: float) -> float:
        """Unsaturated torque [N.m] for deflection x [m], rate x' [m/s], motor angle [rad] and
        velocity [rad/s], with F_d [N] and dF_d/dt [N/s] given by the caller's segment."""
        if control == FORCE:
            # e = (G/r)(F_d - k x)/k: the motor angle that would correct the spring deflection.
            error = (desired - self.k * x) / (self.rho * self.k)
            error_rate = (desired_rate - self.k * xdot) / (self.rho * self.k)
            return self.rho * self.k * x + self.kp * error + self.kd * error_rate
        return self.retract_kp * (self.theta0 - theta) - self.retract_kd * omega

    def gradient(self, control: int) -> tuple[float, float, float, float]:
        """d tau / d (x, x', theta, theta') of the unsaturated law in ``control`` [N.m per unit]."""
        if control == FORCE:
            return self.rho * self.k - self.kp / self.rho, -self.kd / self.rho, 0.0, 0.0
        return 0.0, 0.0, -self.retract_kp, -self.retract_kd

    def clip(self, torque: float) -> float:
        """The torque limited to +-tau_lim [N.m]."""
        return min(max(torque, -self.limit), self.limit)
