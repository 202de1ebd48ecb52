"""Named runs for the monolithic reference: scenario x controller, with ``--set`` overrides.

Part of the analysis side of ``cosim`` (like the reference itself), so it may build the physics
objects. Overrides are ``instance.variable=value`` with instance ``plant``, ``ground`` or
``controller``; unknown names are refused with the nearest known one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from controller import ForceControllerParameters, NominalHopper
from ground import SCENARIOS, GroundSchedule, scenario
from plant import PlantParameters

from cosim.errors import did_you_mean

__all__ = ["CONTROLLERS", "ReferenceCase", "parse_assignment", "reference_case", "nominal_from_start_values"]

CONTROLLERS = ("passive", "force")
_GROUND_OPTIONS = {"drop": ("drop_depth",), "soft": ("soft_compliance",), "undisturbed": ()}
# Nominal-model parameters the controller shares with the plant: a plant override applies to
# both unless the controller's is set too, so "--set plant.body_mass=12" keeps them consistent.
_SHARED = tuple(f.name for f in fields(ForceControllerParameters) if f.name in PlantParameters.field_names())


@dataclass(frozen=True)
class ReferenceCase:
    """Everything a reference run needs."""

    scenario: str
    controller_kind: str
    plant: PlantParameters
    schedule: GroundSchedule
    controller: ForceControllerParameters | None

    @property
    def nominal(self) -> NominalHopper:
        """The nominal hopper of the case (the plant's parameters for the passive run)."""
        if self.controller is not None:
            return self.controller.nominal()
        p = self.plant
        return NominalHopper(p.body_mass, p.gravity, p.spring_stiffness, p.leg_rest_length, p.initial_body_height)


def parse_assignment(text: str) -> tuple[str, str, float | bool]:
    """Split ``instance.variable=value`` into its parts; the value is a float or a bool.

    Raises
    ------
    ValueError
        Naming the assignment when it is malformed or the value is not a finite number.
    """
    target, sep, raw = text.partition("=")
    instance, dot, variable = target.strip().partition(".")
    if not sep or not dot or not instance or not variable:
        raise ValueError(f"--set {text!r}: expected instance.variable=value, for example controller.force_kp=100")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return instance, variable, raw.lower() == "true"
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"--set {text!r}: value {raw!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"--set {text!r}: value {raw!r} is not finite")
    return instance, variable, value


def reference_case(scenario_name: str, controller_kind: str, assignments: list[str] = ()) -> ReferenceCase:
    """Build the parameters of one run.

    Parameters
    ----------
    scenario_name : str
        ``undisturbed``, ``drop`` or ``soft``.
    controller_kind : str
        ``passive`` (locked motor) or ``force``.
    assignments : list of str
        ``instance.variable=value`` overrides.

    Raises
    ------
    ValueError
        For an unknown scenario, controller, instance or variable (with a suggestion), or an
        invalid value (the parameter classes say why).
    """
    if scenario_name not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario_name!r}{did_you_mean(scenario_name, list(SCENARIOS))}; known: {', '.join(SCENARIOS)}")
    if controller_kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller_kind!r}{did_you_mean(controller_kind, list(CONTROLLERS))}; known: {', '.join(CONTROLLERS)}")
    values: dict[str, dict[str, float | bool]] = {"plant": {}, "ground": {}, "controller": {}}
    known = {
        "plant": [n for n in PlantParameters.field_names() if n != "motor_locked"],
        "ground": list(_GROUND_OPTIONS[scenario_name]),
        "controller": [f.name for f in fields(ForceControllerParameters)] if controller_kind == "force" else [],
    }
    for text in assignments:
        instance, variable, value = parse_assignment(text)
        if instance not in values:
            raise ValueError(f"--set {text!r}: unknown instance {instance!r}{did_you_mean(instance, list(values))}; known: plant, ground, controller")
        if variable not in known[instance]:
            names = ", ".join(known[instance]) or "none in this run"
            raise ValueError(f"--set {text!r}: {instance} has no parameter {variable!r}{did_you_mean(variable, known[instance])}; known: {names}")
        values[instance][variable] = value
    plant = PlantParameters(motor_locked=controller_kind == "passive", **values["plant"])
    schedule = scenario(scenario_name, **values["ground"])
    controller = None
    if controller_kind == "force":
        shared = {name: getattr(plant, name) for name in _SHARED}
        controller = replace(ForceControllerParameters(), **{**shared, **values["controller"]})
    return ReferenceCase(scenario_name, controller_kind, plant, schedule, controller)


def nominal_from_start_values(plant_start: dict) -> NominalHopper:
    """The nominal hopper that a plant's start values describe (MODEL.md defaults elsewhere).

    Used by the command line to put the default stop time at three nominal periods; invalid
    values raise ``ValueError`` naming the parameter.
    """
    names = set(PlantParameters.field_names())
    plant = PlantParameters(**{k: v for k, v in plant_start.items() if k in names})
    return NominalHopper(plant.body_mass, plant.gravity, plant.spring_stiffness, plant.leg_rest_length,
                         plant.initial_body_height)
