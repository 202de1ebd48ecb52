"""Hopper mechanics: parameters and the exact event-locating stepper (numpy-free, stdlib only).

See ``docs/physics.md`` section 1 for the equations this package implements.
"""

from .hopper import EVENT_KINDS, HopperPlant, PlantEvent, PlantOutputs, PlantState
from .parameters import PlantParameters

__all__ = ["EVENT_KINDS", "HopperPlant", "PlantEvent", "PlantOutputs", "PlantParameters", "PlantState"]
