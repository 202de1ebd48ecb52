"""The nominal hopper a plant's start values describe."""

from __future__ import annotations

from controller import NominalHopper
from plant import PlantParameters

__all__ = ["nominal_from_start_values"]


def nominal_from_start_values(plant_start: dict) -> NominalHopper:
    """The nominal hopper that a plant's start values describe (the defaults of
    docs/physics.md section 1 elsewhere).

    Used by the command line to put the default stop time at three nominal periods; invalid
    values raise ``ValueError`` naming the parameter.
    """
    names = set(PlantParameters.field_names())
    plant = PlantParameters(**{k: v for k, v in plant_start.items() if k in names})
    return NominalHopper(plant.body_mass, plant.gravity, plant.spring_stiffness, plant.leg_rest_length,
                         plant.initial_body_height)
