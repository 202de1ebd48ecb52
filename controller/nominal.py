"""The ideal passive hopper: the analytic nominal trajectory and toe-force profile (docs/physics.md section 2).

A point mass on a linear leg spring bouncing on rigid flat ground at height 0, released at rest
from ``initial_body_height``. Its motion is periodic and closed-form; the force controller tracks
its stance force on the undisturbed clock (never restarted at the actual touchdown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

__all__ = ["NominalHopper"]


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"NominalHopper.{name} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class NominalHopper:
    """Closed-form periodic motion of the ideal passive hopper.

    Parameters
    ----------
    body_mass : float
        m [kg].
    gravity : float
        g [m/s2].
    spring_stiffness : float
        k [N/m].
    leg_length : float
        Unloaded leg length at touchdown, l_s + l_a [m].
    initial_body_height : float
        Apex height y0 [m], above ``leg_length`` (the hopper starts in flight).

    Attributes
    ----------
    fall_time : float
        t_f = sqrt(2 h / g) with h = y0 - leg_length [s].
    touchdown_speed : float
        v = g t_f [m/s].
    natural_frequency : float
        w = sqrt(k/m) [rad/s].
    static_compression : float
        x_st = g / w**2 [m].
    amplitude : float
        A = sqrt(x_st**2 + (v/w)**2) [m].
    phase : float
        phi = atan2(x_st, v/w) [rad].
    stance_duration : float
        t_s = (pi + 2 phi) / w [s].
    period : float
        T = 2 t_f + t_s [s].
    peak_force : float
        k (x_st + A) [N].
    """

    # Derived constants are cached_property: computed once per instance (the frozen dataclass
    # keeps the fields immutable, so the cache cannot go stale). The controller evaluates the
    # profile at every sample, and the reference at every solver stage.
    body_mass: float = 10.0
    gravity: float = 9.81
    spring_stiffness: float = 1.0e4
    leg_length: float = 0.15
    initial_body_height: float = 0.2275

    def __post_init__(self) -> None:
        for name in ("body_mass", "gravity", "spring_stiffness", "leg_length", "initial_body_height"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if self.initial_body_height <= self.leg_length:
            raise ValueError(
                f"NominalHopper.initial_body_height must exceed leg_length {self.leg_length!r} m "
                f"(the hopper starts in flight), got {self.initial_body_height!r}"
            )

    @cached_property
    def fall_time(self) -> float:
        return math.sqrt(2.0 * (self.initial_body_height - self.leg_length) / self.gravity)

    @cached_property
    def touchdown_speed(self) -> float:
        return self.gravity * self.fall_time

    @cached_property
    def natural_frequency(self) -> float:
        return math.sqrt(self.spring_stiffness / self.body_mass)

    @cached_property
    def static_compression(self) -> float:
        return self.gravity / self.natural_frequency**2

    @cached_property
    def amplitude(self) -> float:
        return math.hypot(self.static_compression, self.touchdown_speed / self.natural_frequency)

    @cached_property
    def phase(self) -> float:
        return math.atan2(self.static_compression, self.touchdown_speed / self.natural_frequency)

    @cached_property
    def stance_duration(self) -> float:
        return (math.pi + 2.0 * self.phase) / self.natural_frequency

    @cached_property
    def period(self) -> float:
        return 2.0 * self.fall_time + self.stance_duration

    @cached_property
    def peak_force(self) -> float:
        return self.spring_stiffness * (self.static_compression + self.amplitude)

    @property
    def minimum_body_height(self) -> float:
        """Lowest body height, leg_length - (x_st + A) [m]."""
        return self.leg_length - self.static_compression - self.amplitude

    @property
    def stance_impulse(self) -> float:
        """Integral of the stance force, m g T (momentum balance over a period) [N.s]."""
        return self.body_mass * self.gravity * self.period

    def compression(self, s: float) -> float:
        """Spring compression x*(s) at ``s`` seconds after touchdown, 0 <= s <= t_s [m]."""
        return self.static_compression + self.amplitude * math.sin(self.natural_frequency * s - self.phase)

    def stance_force(self, s: float) -> float:
        """F*(s) = k x*(s), ``s`` seconds after touchdown, 0 <= s <= t_s [N]."""
        return self.spring_stiffness * self.compression(s)

    def stance_force_rate(self, s: float) -> float:
        """dF*/ds at ``s`` seconds after touchdown, 0 <= s <= t_s [N/s]."""
        w = self.natural_frequency
        return self.spring_stiffness * self.amplitude * w * math.cos(w * s - self.phase)

    def _stance_time(self, t: float) -> float | None:
        """Seconds since the nominal touchdown if ``t`` is inside a nominal stance window."""
        s = t % self.period - self.fall_time
        return s if 0.0 < s < self.stance_duration else None

    def desired_force(self, t: float) -> float:
        """F_d(t) = F*(t mod T - t_f) inside the nominal stance window, else 0 [N]."""
        s = self._stance_time(t)
        return 0.0 if s is None else max(self.stance_force(s), 0.0)

    def desired_force_rate(self, t: float) -> float:
        """dF_d/dt [N/s] (0 outside the window)."""
        s = self._stance_time(t)
        return 0.0 if s is None else self.stance_force_rate(s)

    def body_height(self, t: float) -> float:
        """Nominal body height y*(t) [m]."""
        s = t % self.period
        if s <= self.fall_time:
            return self.initial_body_height - 0.5 * self.gravity * s * s
        if s < self.fall_time + self.stance_duration:
            return self.leg_length - self.compression(s - self.fall_time)
        rise = self.period - s
        return self.initial_body_height - 0.5 * self.gravity * rise * rise

    def body_velocity(self, t: float) -> float:
        """Nominal body velocity y*'(t) [m/s]."""
        s = t % self.period
        if s <= self.fall_time:
            return -self.gravity * s
        if s < self.fall_time + self.stance_duration:
            w = self.natural_frequency
            return -self.amplitude * w * math.cos(w * (s - self.fall_time) - self.phase)
        return self.gravity * (self.period - s)

    def desired_force_array(self, t):
        """:meth:`desired_force` at every time of an array [N] (numpy is imported only here)."""
        import numpy as np

        s = np.asarray(t, dtype=float) % self.period - self.fall_time
        inside = (s > 0.0) & (s < self.stance_duration)
        force = self.spring_stiffness * (self.static_compression + self.amplitude * np.sin(self.natural_frequency * s - self.phase))
        return np.where(inside, np.maximum(force, 0.0), 0.0)

    def body_height_array(self, t):
        """:meth:`body_height` at every time of an array [m] (numpy is imported only here)."""
        import numpy as np

        s = np.asarray(t, dtype=float) % self.period
        fall = self.initial_body_height - 0.5 * self.gravity * s * s
        rise = self.initial_body_height - 0.5 * self.gravity * (self.period - s) ** 2
        stance = self.leg_length - self.static_compression - self.amplitude * np.sin(
            self.natural_frequency * (s - self.fall_time) - self.phase)
        return np.where(s <= self.fall_time, fall, np.where(s < self.fall_time + self.stance_duration, stance, rise))

    def touchdown_time(self, hop: int) -> float:
        """Nominal touchdown of hop ``hop`` (1-based) [s]."""
        return (hop - 1) * self.period + self.fall_time

    def apex_time(self, index: int) -> float:
        """Nominal apex ``index`` [s]; apex 0 is the release at t = 0."""
        return index * self.period
