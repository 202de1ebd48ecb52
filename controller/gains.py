"""Critically damped PD gains from bandwidths, on the rotor (motor-side) inertia.

Gains are motor side: Kp in N.m/rad, Kd in N.m.s/rad. A PD loop on a free inertia J with
Kp = J w**2 and Kd = 2 J w has the double pole -w: critically damped with bandwidth w.
"""

from __future__ import annotations

import math

__all__ = ["critically_damped_gains", "bandwidth_of_gains", "DEFAULT_FORCE_BANDWIDTH_HZ", "DEFAULT_RETRACT_BANDWIDTH_HZ"]

# Project defaults (the thesis gives none): the best point of the reproduction's gain sweep
# (`hopper-cosim reproduce`, report section "Default gains"): the criterion is the worse of the
# drop and soft runs' max CoM deviation relative to the passive hopper's, ties broken by the
# least positive motor work. The report says whether these still are the sweep's best.
DEFAULT_FORCE_BANDWIDTH_HZ = 12.0
DEFAULT_RETRACT_BANDWIDTH_HZ = 10.0


def critically_damped_gains(rotor_inertia: float, bandwidth_hz: float) -> tuple[float, float]:
    """PD gains ``(kp, kd)`` that place a double pole at ``2 pi bandwidth_hz`` on ``rotor_inertia``.

    Parameters
    ----------
    rotor_inertia : float
        J = I / G**2 [kg.m2], > 0.
    bandwidth_hz : float
        Closed-loop bandwidth [Hz], > 0.

    Returns
    -------
    kp : float
        Proportional gain [N.m/rad].
    kd : float
        Derivative gain [N.m.s/rad].
    """
    for name, value in (("rotor_inertia", rotor_inertia), ("bandwidth_hz", bandwidth_hz)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"critically_damped_gains: {name} must be a finite number > 0, got {value!r}")
    w = 2.0 * math.pi * bandwidth_hz
    return rotor_inertia * w * w, 2.0 * rotor_inertia * w


def bandwidth_of_gains(rotor_inertia: float, kp: float) -> float:
    """The bandwidth [Hz] that :func:`critically_damped_gains` would turn into ``kp``."""
    return math.sqrt(kp / rotor_inertia) / (2.0 * math.pi)
