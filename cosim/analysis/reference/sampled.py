"""The reference's side of a sampled controller: the predictive or the adaptive law read at
every sample instant and held until the next.

Unlike the thesis law, which the reference writes out again (:mod:`.law`) to check the
controller package, a sampled law *is* the object of its reference runs: they run
:class:`controller.PredictiveForceController` (or :class:`controller.AdaptiveForceController`)
itself on the reference's own plant and ground, so they check the co-simulation chain (the FMU
adapter, the master, the exact stepper) and not the law. The law's own promises are checked by
its tests.
"""

from __future__ import annotations

import math

import numpy as np

from controller import AdaptiveControllerParameters, AdaptiveForceController, PredictiveControllerParameters, PredictiveForceController
from cosim.analysis.reference.model import HopperOde, Mode

__all__ = ["SampledController", "sample_times"]


def sample_times(period: float, stop_time: float) -> list[float]:
    """The sample instants ``k * period`` inside ``(0, stop_time)`` [s] (as a master's grid)."""
    count = int(math.floor(stop_time / period + 1e-9))
    return [k * period for k in range(1, count + 1) if k * period < stop_time]


class SampledController:
    """A sampled law sampled every ``period`` seconds, its torque held in between.

    Parameters
    ----------
    parameters : PredictiveControllerParameters
        The predictive law's, or :class:`~controller.AdaptiveControllerParameters` for the
        adaptive law.
    period : float
        Sample-and-hold period [s], > 0 (the co-simulation's communication step).
    """

    def __init__(self, parameters: PredictiveControllerParameters, period: float) -> None:
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
            raise ValueError(f"SampledController: period must be a finite number > 0, got {period!r}")
        law = AdaptiveForceController if isinstance(parameters, AdaptiveControllerParameters) else PredictiveForceController
        self.law = law(parameters)
        self.period = float(period)
        self._next = 0
        self.torque = self.desired = 0.0
        self.control = 0

    def sample_if_due(self, t: float, ode: HopperOde, contact: bool, height: float, compliance: float,
                      state: np.ndarray) -> None:
        """Read the law if ``t`` is the next sample instant (within 1e-12 s), and hold its output."""
        due = self._next * self.period
        if abs(t - due) > 1e-12 * max(1.0, abs(due)):
            return
        probe = Mode(contact, 0, 0, height, compliance)
        deflection, rate = ode.measurements(probe, state)
        out = self.law.evaluate(due, deflection, rate, float(state[2]), float(state[3]))
        self.law.advance(due, self.period)
        self.torque, self.desired, self.control = out.motor_torque, out.desired_force, out.mode
        self._next += 1

    def hold(self, mode: Mode) -> Mode:
        """``mode`` with the held output."""
        mode.held, mode.desired, mode.control = self.torque, self.desired, self.control
        return mode
