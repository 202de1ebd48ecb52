"""What the monolithic reference resolves, and numbers below it printed as bounds.

The reproduction's reference runs Radau at rtol 1e-9, atol 1e-11. A difference smaller than
its own error is the solver's noise, not a result. Noise changes from one machine to the next
(another CPU, another BLAS kernel in the LU factorization). Such a number is printed as a bound
("< 1e-10 J"), never as a value.

The floors below were measured on the reproduction's runs (2026-12-22, CPython 3.11.2 and
3.11.7):

- the passive runs are exact in the co-simulation, so their difference from the reference is
  the reference's own error: at most 1.9e-7 mm in the CoM, 4.7e-7 N RMS in the toe force and
  1.5e-7 ms in an event time;
- undisturbed, the thesis law in the reference should not move the motor at all. Its deviation
  from the passive run and its motor work fall with the tolerance: 1.9e-6 mm and 4.6e-11 J at
  rtol 1e-8, 1.8e-7 mm and 5.9e-12 J at 1e-9, 2.4e-8 mm and 2.8e-12 J at 1e-10. Another
  machine gave 1e-11 J at 1e-9, and CI's fresh environment on the project machine 1.1e-11 J.

Each floor is at least 9 times the largest value measured. A result, such as the co-simulation's
7.4 mm drift or the predictive law's 0.0017 mm, is well above its floor and is printed as
itself.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Resolution", "REFERENCE_RESOLUTION", "EXACT", "at_resolution"]


@dataclass(frozen=True)
class Resolution:
    """The smallest differences a computation resolves, per unit.

    Attributes
    ----------
    length_mm : float
        CoM heights and their differences [mm].
    force_n : float
        Toe forces and their RMS differences [N].
    time_ms : float
        Event times [ms].
    work_j : float
        Motor work [J].
    """

    length_mm: float
    force_n: float
    time_ms: float
    work_j: float


# The reproduction's reference (Radau, rtol 1e-9, atol 1e-11): see the module docstring.
REFERENCE_RESOLUTION = Resolution(length_mm=1e-5, force_n=1e-5, time_ms=1e-5, work_j=1e-10)
# The co-simulation alone: the plant is exact, so only rounding limits it, far below any printed digit.
EXACT = Resolution(length_mm=0.0, force_n=0.0, time_ms=0.0, work_j=0.0)


def at_resolution(value: float, floor: float, spec: str = ".3g") -> str:
    """``value`` formatted with ``spec``, or ``< floor`` when its magnitude is below ``floor``.

    Parameters
    ----------
    value : float
        The number, in the unit of ``floor``.
    floor : float
        The smallest magnitude the computation resolves in that unit (0: every value is resolved).
    spec : str
        The format for a resolved value.

    Examples
    --------
    >>> at_resolution(5.92e-12, 1e-10), at_resolution(7.376, 1e-5, ".4g"), at_resolution(2e-12, 0.0)
    ('< 1e-10', '7.376', '2e-12')
    """
    if abs(value) < floor:
        return f"< {floor:g}"
    return format(value, spec)
