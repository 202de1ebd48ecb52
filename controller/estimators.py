"""The adaptive law's estimators: pure functions and small records of what the robot measures,
each tested against analytic cases (tests/unit/test_adaptive.py).

- :class:`FlightReading`: the force sensor's offset and noise, from the deflection in flight.
- :class:`InertiaEstimate`: the rotor inertia, from free-motor steps in flight.
- :func:`flight_velocities`: the liftoff and touchdown velocities of a flight between the same ground.
- :func:`stance_fit`, :func:`solve_stance_fit`: the mass per measured force and the ground's
  compliance, by least squares over a stance, with priors.
- :func:`ballistic`: the body in flight.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["FlightReading", "InertiaEstimate", "NO_SUMS", "ballistic", "flight_velocities", "solve_stance_fit", "stance_fit"]


class FlightReading(NamedTuple):
    """Running mean and variance of the deflection measured in flight (Welford's update; past
    the window, each new sample weighs one window's share, an exponential forgetting).

    Attributes
    ----------
    mean : float
        The offset [m].
    variance : float
        The noise's variance [m2].
    count : int
        Samples in the mean, up to the window.
    """

    mean: float
    variance: float
    count: int

    def update(self, measured: float, window: int) -> FlightReading:
        """With one more flight sample ``measured`` [m], over at most ``window`` samples."""
        count = min(self.count + 1, window)
        mean = self.mean + (measured - self.mean) / count
        variance = self.variance + ((measured - self.mean) * (measured - mean) - self.variance) / count
        return FlightReading(mean, variance, count)

    @property
    def noise(self) -> float:
        """Standard deviation [m]."""
        return math.sqrt(max(self.variance, 0.0))


class InertiaEstimate(NamedTuple):
    """Least squares of the rotor inertia from free-motor steps: J = sum(u dw) / sum(dw**2), with
    u the torque impulse of a step [N.m.s] and dw its velocity change [rad/s].

    Attributes
    ----------
    impulse_velocity, velocity_squared : float
        The two sums, the nominal inertia's prior included.
    """

    impulse_velocity: float
    velocity_squared: float

    @classmethod
    def prior(cls, inertia: float, impulse: float, samples: float) -> InertiaEstimate:
        """The nominal ``inertia`` [kg.m2] weighted as ``samples`` steps of torque impulse ``impulse``."""
        velocity = impulse / inertia
        return cls(samples * impulse * velocity, samples * velocity * velocity)

    def update(self, impulse: float, velocity_change: float) -> InertiaEstimate:
        return InertiaEstimate(self.impulse_velocity + impulse * velocity_change,
                               self.velocity_squared + velocity_change * velocity_change)

    @property
    def value(self) -> float:
        """J [kg.m2]."""
        return self.impulse_velocity / self.velocity_squared


def flight_velocities(duration: float, liftoff_leg: float, touchdown_leg: float, gravity: float) -> tuple[float, float]:
    """Liftoff and touchdown velocities [m/s] of a ballistic flight between the same ground.

    The body is ``liftoff_leg`` [m] above the toe when it leaves and ``touchdown_leg`` [m] when it
    lands (unloaded leg lengths), ``duration`` [s] later; with the ground at one height the
    body rose by their difference: y_td - y_lo = v_lo T - g T**2 / 2.
    """
    liftoff = (touchdown_leg - liftoff_leg) / duration + gravity * duration / 2.0
    return liftoff, liftoff - gravity * duration


NO_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0)
"""The sums of :func:`stance_fit` before the first sample."""


def stance_fit(sums: tuple, moment: float, force: float, residual: float) -> tuple:
    """The least-squares sums of a stance with one more sample.

    The body's height in stance is the touchdown state carried on, y_td + v_td t - g t**2/2, plus
    ``moment`` / m; the leg says it is the ground's height plus the loaded leg, minus the ground's
    give c F. ``residual`` is the leg's height less the carried state [m]: moment a + force c =
    residual, for a = 1/m [1/kg] and c the ground's compliance [m/N]. The sums are those of the
    normal equations: (sum M M, sum M F, sum F F, sum M r, sum F r).
    """
    mm, mf, ff, mr, fr = sums
    return (mm + moment * moment, mf + moment * force, ff + force * force, mr + moment * residual, fr + force * residual)


def solve_stance_fit(sums: tuple, prior_mass: float, mass_weight: float, compliance_weight: float) -> tuple[float, float]:
    """The mass [kg] and ground compliance [m/N] that fit a stance's sums, with priors.

    The prior is ``prior_mass`` weighted ``mass_weight`` [N2.s4] and a rigid ground weighted
    ``compliance_weight`` [N2]; with no samples the answer is the prior.
    """
    mm, mf, ff, mr, fr = sums
    a0 = 1.0 / prior_mass
    mm, mr, ff = mm + mass_weight, mr + mass_weight * a0, ff + compliance_weight
    determinant = mm * ff - mf * mf
    if not determinant > 0.0:
        return prior_mass, 0.0
    a = (mr * ff - fr * mf) / determinant
    c = (mm * fr - mf * mr) / determinant
    if not a > 0.0:
        return prior_mass, c
    return 1.0 / a, c


def ballistic(height: float, velocity: float, span: float, gravity: float) -> tuple[float, float]:
    """Height [m] and velocity [m/s] of a body in free fall ``span`` [s] after it was at
    ``height`` with ``velocity``."""
    return height + velocity * span - gravity * span * span / 2.0, velocity - gravity * span
