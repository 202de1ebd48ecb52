"""Named runs for the monolithic reference: scenario x controller, with ``--set`` overrides.

Part of the analysis side of ``cosim`` (like the reference itself), so it may build the physics
objects. Overrides are ``instance.variable=value`` with instance ``plant``, ``ground`` or
``controller``; unknown names are refused with the nearest known one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from controller import AdaptiveControllerParameters, ForceControllerParameters, NominalHopper, PredictiveControllerParameters
from cosim.errors import did_you_mean
from cosim.system.assignments import parse_value, split_assignment
from cosim.system.controllers import REFERENCE_LAWS, SAMPLED_LAWS
from ground import SCENARIOS, GroundSchedule, scenario
from plant import PlantParameters

__all__ = ["CONTROLLERS", "SAMPLED", "ReferenceCase", "parse_assignment", "reference_case"]

# The reference's kinds of controller, from the one controller table: locked motor, the
# continuous thesis law, or the predictive or adaptive law sampled and held at the step.
CONTROLLERS = REFERENCE_LAWS
SAMPLED = SAMPLED_LAWS
# The parameters of each law's controller (the passive hopper has none).
_PARAMETERS = {"force": ForceControllerParameters, "predictive": PredictiveControllerParameters,
               "adaptive": AdaptiveControllerParameters}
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
    controller: ForceControllerParameters | PredictiveControllerParameters | None

    @property
    def nominal(self) -> NominalHopper:
        """The nominal hopper of the case (the plant's parameters for the passive run)."""
        if self.controller is not None:
            return self.controller.nominal()
        p = self.plant
        return NominalHopper(p.body_mass, p.gravity, p.spring_stiffness, p.leg_rest_length, p.initial_body_height)


def parse_assignment(text: str) -> tuple[str, str, float | bool]:
    """Split ``instance.variable=value`` with the one ``--set`` parser; the value must be a
    finite number or a bool (the reference's parameters are all Real or Boolean).

    Raises
    ------
    ValueError
        Naming the assignment when it is malformed or the value is not a finite number.
    """
    instance, variable, raw = split_assignment(text)
    value = parse_value(raw, f"{instance}.{variable}")
    if isinstance(value, str):
        raise ValueError(f"--set {text!r}: value {raw!r} is not a number")
    return instance, variable, value if isinstance(value, bool) else float(value)


def reference_case(scenario_name: str, controller_kind: str, assignments: list[str] = ()) -> ReferenceCase:
    """Build the parameters of one run.

    Parameters
    ----------
    scenario_name : str
        ``undisturbed``, ``drop`` or ``soft``.
    controller_kind : str
        ``passive`` (locked motor), ``force`` (the thesis law), ``predictive`` or ``adaptive``.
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
        "controller": [f.name for f in fields(_PARAMETERS[controller_kind])] if controller_kind in _PARAMETERS else [],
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
    if controller_kind in _PARAMETERS:
        shared = {name: getattr(plant, name) for name in _SHARED}
        controller = replace(_PARAMETERS[controller_kind](), **{**shared, **values["controller"]})
    return ReferenceCase(scenario_name, controller_kind, plant, schedule, controller)
