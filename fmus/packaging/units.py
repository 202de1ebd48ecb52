"""SI unit definitions for the model descriptions (build time only).

Each unit string used at the end of a variable description maps to its exponents of the SI
base units (and rad, which FMI 2 lists as a base unit), as FMI 2.0 ``<BaseUnit>`` wants them.
"""

from __future__ import annotations

__all__ = ["BASE_UNITS", "DISPLAY_UNITS"]

BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/s": {"kg": 1, "m": 1, "s": -3},
    "N/m": {"kg": 1, "s": -2},
    "m/N": {"kg": -1, "s": 2},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}

# Display units of the FMI 3 descriptions, by unit: (name, factor), the displayed value being
# factor * value. A motor's angle reads in degrees and its speed in revolutions per minute.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "rad": ("deg", 180.0 / 3.141592653589793),
    "rad/s": ("rpm", 60.0 / (2.0 * 3.141592653589793)),
}
