"""The reference's right-hand side: docs/physics.md's plant, ground contact and continuous controller
written out as one ODE in the state (y, y', theta, theta', motor work), mode by mode.

A :class:`Mode` is what stays fixed over one integration segment (contact, control branch,
saturation, the ground surface, the stance window); within a segment the right-hand side is
smooth, and :class:`HopperOde` gives it with its analytic Jacobian. The plant's equations are
written out here, the controller's and the nominal profile's in :mod:`.law`: nothing of the
exact stepper, the controller package's law or the ground package's player runs in the reference.
"""

from __future__ import annotations

import numpy as np

from controller import ForceControllerParameters, PredictiveControllerParameters
from cosim.analysis.reference.law import FLIGHT, FORCE, ThesisLaw
from plant import PlantParameters

__all__ = ["LOOK_AHEAD", "Mode", "HopperOde"]

# [s] How far past an instant a mode decision looks (see ``Segments.mode_after``): far above the
# solver's event-location error (about 1e-15 s), far below any time scale of the model.
LOOK_AHEAD = 1e-10


class Mode:
    """What stays fixed over one integration segment."""

    __slots__ = ("contact", "control", "saturation", "height", "compliance", "window_start", "held", "desired")

    def __init__(
        self, contact: bool, control: int, saturation: int, height: float, compliance: float,
        window_start: float | None = None, held: float = 0.0, desired: float = 0.0,
    ) -> None:
        self.contact, self.control, self.saturation = contact, control, saturation
        self.height, self.compliance = height, compliance
        # Nominal touchdown time of the stance window the segment lies in, None outside one.
        self.window_start = window_start
        # A sampled controller's torque held over the segment [N.m] and its desired force [N].
        self.held, self.desired = held, desired


class HopperOde:
    """The hopper's equations for the reference.

    Parameters
    ----------
    plant : PlantParameters
    controller : ForceControllerParameters, PredictiveControllerParameters or None
        None for the passive (locked-motor) hopper. The predictive law is sampled: its torque is
        held over each segment (:attr:`Mode.held`) and :attr:`law` is None.
    """

    def __init__(self, plant: PlantParameters, controller: ForceControllerParameters | PredictiveControllerParameters | None) -> None:
        self.plant = plant
        self.m, self.g, self.k = plant.body_mass, plant.gravity, plant.spring_stiffness
        self.rho, self.inertia = plant.transmission, plant.rotor_inertia
        self.rest = plant.actuator_rest_length + plant.spring_rest_length
        self.locked = plant.motor_locked
        self.limit = plant.motor_torque_limit
        self.sampled = isinstance(controller, PredictiveControllerParameters)
        self.law = ThesisLaw(controller) if controller is not None and not self.sampled else None

    def toe_height(self, s: np.ndarray) -> float:
        """Height of the unloaded toe [m] (only meaningful in flight)."""
        return s[0] - self.rest - self.rho * s[2]

    def overlap(self, mode: Mode, s: np.ndarray) -> float:
        """Leg overlap d [m]: how far the unloaded toe would sit below the surface."""
        return mode.height + self.rest - s[0] + self.rho * s[2]

    def stiffness(self, mode: Mode) -> float:
        """Series stiffness of spring and ground [N/m]."""
        return 1.0 / (1.0 / self.k + mode.compliance)

    def measurements(self, mode: Mode, s: np.ndarray) -> tuple[float, float]:
        """Spring deflection x [m] and rate x' [m/s]."""
        if not mode.contact:
            return 0.0, 0.0
        ratio = self.stiffness(mode) / self.k
        return ratio * self.overlap(mode, s), ratio * (-s[1] + self.rho * s[3])

    def raw_torque(self, mode: Mode, t: float, s: np.ndarray) -> float:
        """The continuous law's torque before saturation [N.m]."""
        x, xdot = self.measurements(mode, s)
        desired, desired_rate = self.desired_force(mode, t)
        return self.law.torque(mode.control, desired, desired_rate, x, xdot, s[2], s[3])

    def applied_torque(self, mode: Mode, t: float, s: np.ndarray) -> float:
        """The torque the motor applies in this segment [N.m] (0 with no controller, the held
        torque, clipped, with a sampled one)."""
        if self.law is None:
            return min(max(mode.held, -self.limit), self.limit) if self.sampled else 0.0
        if mode.saturation:
            return mode.saturation * self.limit
        return self.raw_torque(mode, t, s)

    def rhs(self, t: float, s: np.ndarray, mode: Mode) -> list[float]:
        """d(state)/dt in this segment."""
        force = self.stiffness(mode) * self.overlap(mode, s) if mode.contact else 0.0
        if self.locked:
            return [s[1], force / self.m - self.g, 0.0, 0.0, 0.0]
        tau = self.applied_torque(mode, t, s)
        return [s[1], force / self.m - self.g, s[3], (tau - self.rho * force) / self.inertia, tau * s[3]]

    def jacobian(self, t: float, s: np.ndarray, mode: Mode) -> np.ndarray:
        """Analytic d(rhs)/d(state): cheaper and better conditioned than finite differences."""
        k_e = self.stiffness(mode) if mode.contact else 0.0
        jac = np.zeros((5, 5))
        jac[0, 1] = 1.0
        jac[1, 0], jac[1, 2] = -k_e / self.m, self.rho * k_e / self.m
        if self.locked:
            return jac
        # d tau / d (y, v, theta, omega) of the law in this segment's branch, by the chain rule
        # through the measurements: x = (k_e/k) d with d' = -y' + rho theta'.
        grad = np.zeros(4)
        if self.law is not None and not mode.saturation:
            per_x, per_rate, per_theta, per_omega = self.law.gradient(mode.control)
            ratio = k_e / self.k
            grad[:] = (-ratio * per_x, -ratio * per_rate, self.rho * ratio * per_x + per_theta,
                       self.rho * ratio * per_rate + per_omega)
        tau = self.applied_torque(mode, t, s)
        jac[2, 3] = 1.0
        jac[3, :4] = grad / self.inertia
        jac[3, 0] += self.rho * k_e / self.inertia
        jac[3, 2] -= self.rho * self.rho * k_e / self.inertia
        jac[4, :4] = s[3] * grad
        jac[4, 3] += tau
        return jac

    def window_of(self, t_mid: float) -> float | None:
        """Nominal touchdown time of the stance window holding ``t_mid`` [s], None outside one."""
        if self.law is None:
            return None
        return self.law.nominal.window_start(t_mid)

    def control_mode(self, contact: bool, window_start: float | None) -> int:
        """The law's branch: force mode in contact or inside a nominal stance window."""
        if self.law is None:
            return FLIGHT
        return FORCE if contact or window_start is not None else FLIGHT

    def desired_force(self, mode: Mode, t: float) -> tuple[float, float]:
        """Nominal toe force [N] and its rate [N/s] at ``t``."""
        if mode.window_start is None:
            return 0.0, 0.0
        s = t - mode.window_start
        return self.law.nominal.force(s), self.law.nominal.force_rate(s)

    def ahead(self, mode: Mode, t: float, s: np.ndarray) -> np.ndarray:
        """The state a hair (:data:`LOOK_AHEAD`) later along the right-hand side: mode decisions are
        taken there, so a state sitting exactly on a switching surface, as after every located
        event, is put on the side it is about to enter."""
        return s + LOOK_AHEAD * np.asarray(self.rhs(t, s, mode))

    def contact_after(self, t: float, s: np.ndarray, height: float, compliance: float) -> bool:
        """Whether the toe is loaded just after ``t`` on the given surface."""
        probe = Mode(False, FLIGHT, 0, height, compliance)
        return self.overlap(probe, s) + LOOK_AHEAD * (-s[1] + self.rho * s[3]) > 0.0

    def saturation_after(self, mode: Mode, t: float, s: np.ndarray) -> int:
        """-1, 0 or 1: the saturation the torque is in just after ``t``."""
        if self.law is None:
            return 0
        tau = self.raw_torque(mode, t + LOOK_AHEAD, self.ahead(mode, t, s))
        return 1 if tau > self.limit else (-1 if tau < -self.limit else 0)

