"""Nominal passive hopper and the thesis force controller (numpy-free, stdlib only).

See ``MODEL.md`` sections 2 and 3.
"""

from .force import FLIGHT_MODE, FORCE_MODE, ControlOutput, ForceController, ForceControllerParameters
from .gains import DEFAULT_FORCE_BANDWIDTH_HZ, DEFAULT_RETRACT_BANDWIDTH_HZ, bandwidth_of_gains, critically_damped_gains
from .nominal import NominalHopper

__all__ = [
    "DEFAULT_FORCE_BANDWIDTH_HZ", "DEFAULT_RETRACT_BANDWIDTH_HZ", "FLIGHT_MODE", "FORCE_MODE",
    "ControlOutput", "ForceController", "ForceControllerParameters", "NominalHopper",
    "bandwidth_of_gains", "critically_damped_gains",
]
