"""The scenario names the commands take, from the one list the ground package keeps, and the
check of a ``ground.scenario`` start value with the nearest name."""

from __future__ import annotations

from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.fmi.builtin import fmi2_name
from cosim.system.spec import SystemSpec
from ground import DISTURBANCES, SCENARIO_NAMES

__all__ = ["DISTURBANCES", "SCENARIO_NAMES", "check_scenario_name", "check_scenario_value", "check_ground_reach"]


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


def check_ground_reach(nominal, ground_start: dict, origins: dict) -> None:
    """A ground that rises above the toe at the apex (a negative drop depth, a random terrain's
    highest surface) cannot be met by the hopper: the leg would start inside it. Refused,
    naming the option, the height and the limit.

    ``nominal`` is the :class:`~controller.NominalHopper` of the plant's start values.

    Raises
    ------
    SystemDescriptionError
        Listing each such value.
    """
    clearance = nominal.initial_body_height - nominal.leg_length  # the toe's height at the apex [m]
    problems = []
    for name, raised in (("drop_depth", lambda v: -v), ("terrain_height_max", lambda v: v)):
        value = ground_start.get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and raised(value) >= clearance:
            where = origins.get(f"ground.{name}", f"ground.{name} = {value!r}")
            problems.append(f"{where}: raises the ground {raised(value):g} m, to or above the toe at the apex "
                            f"({clearance:.4g} m up): the leg would start inside it; the hopper can meet a ground up to "
                            f"{clearance:.4g} m above the first one")
    if problems:
        raise SystemDescriptionError(problems)


def check_scenario_value(system: SystemSpec, starts: dict, origins: dict) -> None:
    """A ``--set ground.scenario=...`` for our Ground FMU is checked here, with the nearest name,
    rather than refused by the FMU at initialization with the list only."""
    value = starts.get("ground.scenario")
    try:
        ours = fmi2_name(system.component("ground").fmu) == "builtin:Ground"
    except KeyError:
        return
    if ours and isinstance(value, str) and value not in SCENARIO_NAMES:
        raise SystemDescriptionError(f"{origins.get('ground.scenario', 'ground.scenario')}: unknown scenario {value!r}"
                                     f"{did_you_mean(value, SCENARIO_NAMES)}; known: {', '.join(SCENARIO_NAMES)}")
