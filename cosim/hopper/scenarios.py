"""The scenario names the commands take, from the one list the ground package keeps, and the
check of a ``ground.scenario`` start value with the nearest name."""

from __future__ import annotations

from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.system.spec import SystemSpec
from ground import DISTURBANCES, SCENARIO_NAMES

__all__ = ["DISTURBANCES", "SCENARIO_NAMES", "check_scenario_name", "check_scenario_value"]


def check_scenario_name(scenario: str) -> None:
    """A scenario typed on the command line is one of :data:`SCENARIO_NAMES`.

    Raises
    ------
    SystemDescriptionError
        Naming the nearest known scenario.
    """
    if scenario not in SCENARIO_NAMES:
        raise SystemDescriptionError(f"unknown scenario {scenario!r}{did_you_mean(scenario, SCENARIO_NAMES)}; "
                                     f"known: {', '.join(SCENARIO_NAMES)}")


def check_scenario_value(system: SystemSpec, starts: dict, origins: dict) -> None:
    """A ``--set ground.scenario=...`` for our Ground FMU is checked here, with the nearest name,
    rather than refused by the FMU at initialization with the list only."""
    value = starts.get("ground.scenario")
    try:
        ours = system.component("ground").fmu == "builtin:Ground"
    except KeyError:
        return
    if ours and isinstance(value, str) and value not in SCENARIO_NAMES:
        raise SystemDescriptionError(f"{origins.get('ground.scenario', 'ground.scenario')}: unknown scenario {value!r}"
                                     f"{did_you_mean(value, SCENARIO_NAMES)}; known: {', '.join(SCENARIO_NAMES)}")
