"""Nominal passive hopper, the thesis force controller, the predictive sampled law and the
adaptive law (numpy-free, stdlib only).

See ``docs/physics.md`` sections 2 and 3 for the first two, :mod:`controller.predictive` for the
third and :mod:`controller.adaptive` for the fourth.
"""

from .adaptive import AdaptiveControllerParameters, AdaptiveForceController, AdaptiveMemory, AdaptiveOutput
from .force import FLIGHT_MODE, FORCE_MODE, ControlOutput, ForceController, ForceControllerParameters
from .gains import DEFAULT_FORCE_BANDWIDTH_HZ, DEFAULT_RETRACT_BANDWIDTH_HZ, bandwidth_of_gains, critically_damped_gains
from .nominal import NominalHopper
from .predictive import PredictiveControllerParameters, PredictiveForceController, PredictiveMemory, PredictiveOutput

__all__ = [
    "AdaptiveControllerParameters", "AdaptiveForceController", "AdaptiveMemory", "AdaptiveOutput",
    "DEFAULT_FORCE_BANDWIDTH_HZ", "DEFAULT_RETRACT_BANDWIDTH_HZ", "FLIGHT_MODE", "FORCE_MODE",
    "ControlOutput", "ForceController", "ForceControllerParameters", "NominalHopper",
    "PredictiveControllerParameters", "PredictiveForceController", "PredictiveMemory", "PredictiveOutput",
    "bandwidth_of_gains", "critically_damped_gains",
]
