"""Closed-form motion of the hopper in one contact mode with held inputs.

Between events the plant is linear and time-invariant. Everything follows from the overlap
``d = C - y + rho*theta`` (``C = y_g + l_a + l_s``, ``rho = r/G``), whose equation in either mode is

    d'' = a_d - w**2 * d,

with ``a_d = g + rho*tau_a/J`` (``g`` for a locked motor) and ``w**2 = k_e*(1/m + rho**2/J)`` in
contact (``k_e/m`` locked), ``w = 0`` in flight. The toe force is ``F = k_e*d``; body and motor
follow by integrating it twice, so position and velocity are closed-form functions of time.
Events (touchdown, liftoff, apex, spring bottoming) are roots of a quadratic (flight) or of a
constant plus a sinusoid (contact) and are solved analytically, not iterated.
"""

from __future__ import annotations

import math

__all__ = ["Segment", "first_quadratic_crossing", "first_sinusoid_crossing"]

_TWO_PI = 2.0 * math.pi


def first_quadratic_crossing(c0: float, c1: float, c2: float, horizon: float) -> float | None:
    """First upward zero crossing of ``c0 + c1*t + c2*t**2`` in ``(0, horizon]``.

    Parameters
    ----------
    c0, c1, c2 : float
        Polynomial coefficients [unit, unit/s, unit/s2].
    horizon : float
        Length of the search interval [s].

    Returns
    -------
    float or None
        The crossing time [s], or ``None`` when there is none (tangencies are not crossings).
    """
    if c2 == 0.0:
        roots = (-c0 / c1,) if c1 != 0.0 else ()
    else:
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc <= 0.0:
            return None
        # Stable form: never subtract nearly equal numbers.
        q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
        roots = (q / c2, c0 / q) if q != 0.0 else (0.0,)
    best = None
    for root in roots:
        if 0.0 < root <= horizon and c1 + 2.0 * c2 * root > 0.0:
            if best is None or root < best:
                best = root
    return best


def first_sinusoid_crossing(
    mean: float, cos_amp: float, sin_amp: float, w: float, level: float, upward: bool, horizon: float
) -> float | None:
    """First crossing of ``level`` by ``mean + cos_amp*cos(w t) + sin_amp*sin(w t)`` in ``(0, horizon]``.

    Parameters
    ----------
    mean, cos_amp, sin_amp : float
        The signal's offset and amplitudes [unit].
    w : float
        Angular frequency [rad/s], > 0.
    level : float
        Level to cross [unit].
    upward : bool
        ``True`` for a crossing with positive slope, ``False`` for negative slope.
    horizon : float
        Length of the search interval [s].

    Returns
    -------
    float or None
        The crossing time [s], or ``None``.
    """
    amplitude = math.hypot(cos_amp, sin_amp)
    if amplitude == 0.0:
        return None
    ratio = (level - mean) / amplitude
    if not -1.0 < ratio < 1.0:
        return None
    # signal = mean + amplitude*cos(w t - phase); it falls through the level at
    # w t - phase = +acos(ratio) and rises through it at -acos(ratio), modulo 2 pi.
    phase = math.atan2(sin_amp, cos_amp)
    half_width = math.acos(ratio)
    angle = (phase - half_width if upward else phase + half_width) % _TWO_PI
    t = angle / w
    return t if 0.0 < t <= horizon else None


class Segment:
    """Exact motion from one state over a stretch with constant mode and inputs.

    Parameters
    ----------
    y0, v0 : float
        Body height [m] and velocity [m/s] at the start.
    theta0, omega0 : float
        Motor angle [rad] and velocity [rad/s] at the start.
    overlap0, overlap_rate0 : float
        Overlap d [m] and its rate [m/s] at the start.
    gravity : float
        g [m/s2].
    motor_accel : float
        Motor angular acceleration from the applied torque alone, tau_a / J [rad/s2]
        (0 for a locked motor).
    body_gain, motor_gain : float
        k_e/m [1/s2] and rho*k_e/J [rad/(m.s2)] in contact, 0 in flight (and motor_gain 0 locked).
    overlap_accel : float
        a_d [m/s2].
    w : float
        Angular frequency of the overlap [rad/s], 0 in flight.
    locked : bool
        The motor does not move.
    trig : tuple of float or None
        Pre-computed ``(cos(w*h), sin(w*h))`` for the time at which :meth:`at` will be called.
    """

    __slots__ = (
        "y0", "v0", "theta0", "omega0", "d0", "dv0", "gravity", "motor_accel",
        "body_gain", "motor_gain", "overlap_accel", "w", "locked", "d_eq", "cos_amp", "sin_amp",
    )

    def __init__(
        self,
        y0: float, v0: float, theta0: float, omega0: float,
        overlap0: float, overlap_rate0: float,
        gravity: float, motor_accel: float, body_gain: float, motor_gain: float,
        overlap_accel: float, w: float, locked: bool,
    ) -> None:
        self.y0, self.v0, self.theta0, self.omega0 = y0, v0, theta0, omega0
        self.d0, self.dv0 = overlap0, overlap_rate0
        self.gravity, self.motor_accel = gravity, motor_accel
        self.body_gain, self.motor_gain = body_gain, motor_gain
        self.overlap_accel, self.w, self.locked = overlap_accel, w, locked
        if w > 0.0:
            self.d_eq = overlap_accel / (w * w)
            self.cos_amp = overlap0 - self.d_eq
            self.sin_amp = overlap_rate0 / w
        else:
            self.d_eq = self.cos_amp = self.sin_amp = 0.0

    def overlap_crossing(self, level: float, upward: bool, horizon: float) -> float | None:
        """First time in ``(0, horizon]`` at which the overlap d crosses ``level`` [s]."""
        if self.w > 0.0:
            return first_sinusoid_crossing(self.d_eq, self.cos_amp, self.sin_amp, self.w, level, upward, horizon)
        sign = 1.0 if upward else -1.0
        return first_quadratic_crossing(
            sign * (self.d0 - level), sign * self.dv0, sign * 0.5 * self.overlap_accel, horizon
        )

    def max_overlap(self, t_end: float) -> float:
        """Largest overlap d over ``[0, t_end]`` [m] (contact segments: a crest of the sinusoid
        or an end point; flight segments: an end point of the parabola or its vertex)."""
        best = max(self.d0, self.overlap_at(t_end))
        if self.w > 0.0:
            amplitude = math.hypot(self.cos_amp, self.sin_amp)
            crest = (math.atan2(self.sin_amp, self.cos_amp) % _TWO_PI) / self.w
            if 0.0 < crest < t_end:
                best = max(best, self.d_eq + amplitude)
        elif self.overlap_accel < 0.0:
            vertex = -self.dv0 / self.overlap_accel
            if 0.0 < vertex < t_end:
                best = max(best, self.overlap_at(vertex))
        return best

    def overlap_at(self, t: float) -> float:
        """Overlap d at ``t`` after the start [m]."""
        if self.w > 0.0:
            return self.d_eq + self.cos_amp * math.cos(self.w * t) + self.sin_amp * math.sin(self.w * t)
        return self.d0 + t * (self.dv0 + 0.5 * self.overlap_accel * t)

    def at(self, t: float, trig: tuple[float, float] | None = None) -> tuple[float, float, float, float]:
        """State ``(y, v, theta, omega)`` at time ``t`` after the start [m, m/s, rad, rad/s].

        ``trig`` may carry a cached ``(cos(w t), sin(w t))``.
        """
        y = self.y0 + t * (self.v0 - 0.5 * self.gravity * t)
        v = self.v0 - self.gravity * t
        if self.w > 0.0:
            w = self.w
            c, s = trig if trig is not None else (math.cos(w * t), math.sin(w * t))
            # First and second time integrals of d(t) = d_eq + A cos(wt) + B sin(wt).
            first = self.d_eq * t + (self.cos_amp * s + self.sin_amp * (1.0 - c)) / w
            second = 0.5 * self.d_eq * t * t + (self.cos_amp * (1.0 - c) + self.sin_amp * (w * t - s)) / (w * w)
        else:
            first = second = 0.0
        y += self.body_gain * second
        v += self.body_gain * first
        if self.locked:
            return y, v, self.theta0, 0.0
        theta = self.theta0 + t * (self.omega0 + 0.5 * self.motor_accel * t) - self.motor_gain * second
        omega = self.omega0 + self.motor_accel * t - self.motor_gain * first
        return y, v, theta, omega
