"""From command-line words to a ready system: the one table of scenarios, controllers and
couplings, the one ``--set`` parser, and :func:`prepare_system`.

Every command (``run``, ``sweep``, ``export-ssp``, ``reproduce``, ``reference``) takes its
names and their help from here, so a controller added here is offered everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from controller import NominalHopper
from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.system.spec import COUPLINGS, SHIPPED_SYSTEMS, SystemSpec, load_system
from ground import SCENARIOS as GROUND_SCENARIOS
from plant import PlantParameters

__all__ = ["ControllerPreset", "check_scenario_value", "date_measurements", "CONTROLLERS", "CONTROLLER_SYSTEMS", "COUPLINGS", "SCENARIO_NAMES", "DISTURBANCES",
           "controller_help", "law_name", "split_assignment", "parse_value", "prepare_system", "nominal_from_start_values"]


@dataclass(frozen=True)
class ControllerPreset:
    """A ``--controller`` name: which shipped system it runs, for the force system which
    controller FMU, and which law the reference runs for it.

    Attributes
    ----------
    name : str
    system : str
        ``passive`` or ``force``: the shipped system file, and the reference's kind of controller.
    fmu : str or None
        The controller FMU when it is not the system file's own.
    help : str
        One phrase for ``--help``.
    reference : str
        The reference's kind of controller for this law (``passive``, ``force`` or
        ``predictive``: :data:`cosim.analysis.cases.CONTROLLERS`).
    law : str
        What the reports, figures and tables call it ("thesis law", "predictive law").
    """

    name: str
    system: str
    fmu: str | None
    help: str
    reference: str
    law: str


CONTROLLERS = {preset.name: preset for preset in (
    ControllerPreset("passive", "passive", None, "locked motor", "passive", "passive"),
    ControllerPreset("force", "force", None, "thesis law, Python FMU", "force", "thesis law"),
    ControllerPreset("force-c", "force", "builtin:ForceControllerC", "thesis law, C, FMI 2", "force", "thesis law (C)"),
    ControllerPreset("force-c3", "force", "builtin:ForceControllerC3", "thesis law, C, FMI 3", "force", "thesis law (C, FMI 3)"),
    ControllerPreset("predictive", "force", "builtin:PredictiveController", "predictive sampled law (beyond the thesis), Python FMU",
                     "predictive", "predictive law"),
)}
CONTROLLER_SYSTEMS = {name: SHIPPED_SYSTEMS[preset.system] for name, preset in CONTROLLERS.items()}
# The disturbance scenarios of MODEL.md (the reference and the reproduction run these) and the
# seeded random terrain, which only the co-simulation's ground FMU has.
DISTURBANCES = tuple(GROUND_SCENARIOS)
SCENARIO_NAMES = (*DISTURBANCES, "random")


def law_name(controller: str) -> str:
    """What reports call a ``--controller`` name's law ("thesis law", "predictive law"); an
    unknown name is returned as it is."""
    return CONTROLLERS[controller].law if controller in CONTROLLERS else controller


def controller_help(default: str | None = "force") -> str:
    """``--controller`` help listing every controller."""
    names = ", ".join(f"{name} ({preset.help})" for name, preset in CONTROLLERS.items())
    return names + (f"; default {default}" if default else "")


def split_assignment(text: str, option: str = "--set", form: str = "VALUE") -> tuple[str, str, str]:
    """Split ``instance.variable=VALUE`` (``--set``, ``--grid``) into its three parts, stripped.

    Raises
    ------
    SystemDescriptionError
        Naming the option and the text when it is malformed.
    """
    target, sep, raw = text.partition("=")
    instance, dot, variable = target.strip().partition(".")
    if not sep or not dot or not instance or not variable:
        raise SystemDescriptionError(f"{option} {text!r}: expected instance.variable={form}")
    return instance, variable.strip(), raw.strip()


def _list_items(text: str) -> list[str]:
    """The comma-separated items of a list's inside, commas within nested brackets kept."""
    items, depth, current = [], 0, ""
    for char in text:
        depth += {"[": 1, "]": -1}.get(char, 0)
        if char == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += char
    return items + [current] if current.strip() or items else items


def parse_value(text: str, name: str | None = None):
    """A ``--set`` value: ``true``/``false``, an integer, a finite float, ``[v1, v2, ...]``
    (a whole array, nested for more dimensions), else the string itself.

    Raises
    ------
    SystemDescriptionError
        For a non-finite number, naming ``name`` when given.
    """
    stripped = text.strip()
    if stripped.startswith("[") and stripped.endswith("]"):
        return [parse_value(item, name) for item in _list_items(stripped[1:-1])]
    lowered = stripped.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return text
    if not math.isfinite(value):
        raise SystemDescriptionError(f"{name + ': ' if name else ''}value {text!r} is not finite")
    return value


def _start_values(pairs: list[str]) -> dict[str, str]:
    """``--set`` texts as ``{"instance.variable": raw value}``; every malformed one reported at once."""
    result, problems = {}, []
    for text in pairs:
        try:
            instance, variable, value = split_assignment(text)
        except SystemDescriptionError as error:
            problems += error.problems
            continue
        result[f"{instance}.{variable}"] = value
    if problems:
        raise SystemDescriptionError(problems)
    return result


def _fmu_swaps(pairs: list[str]) -> dict[str, str]:
    """``--fmu`` texts as ``{instance: path}``; every malformed one reported at once."""
    result, problems = {}, []
    for text in pairs:
        key, sep, value = text.partition("=")
        if not sep:
            problems.append(f"--fmu {text!r}: expected instance=VALUE")
            continue
        result[key.strip()] = value.strip()
    if problems:
        raise SystemDescriptionError(problems)
    return result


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


def prepare_system(
    scenario: str | None,
    controller: str = "force",
    system_path: str | Path | None = None,
    step_size: float | None = None,
    stop_time: float | None = None,
    coupling: str | None = None,
    assignments: list[str] = (),
    fmu_overrides: list[str] = (),
) -> SystemSpec:
    """The system a ``run`` command describes.

    Parameters
    ----------
    scenario : str or None
        Sets ``ground.scenario`` (undisturbed, drop, soft, random); None keeps the file's.
    controller : str
        A key of :data:`CONTROLLERS`: which shipped system (and controller FMU) to use when
        ``system_path`` is None.
    system_path : path, optional
        A system file of one's own.
    step_size, stop_time : float, optional
        Override the experiment; the default stop time is three nominal periods of the plant's
        start values.
    coupling : str, optional
        ``gauss-seidel`` or ``jacobi``.
    assignments : list of str
        ``instance.variable=value`` start values.
    fmu_overrides : list of str
        ``instance=PATH``: swap a component's FMU (for example another controller).

    Raises
    ------
    SystemDescriptionError
        With every problem found in the options.
    """
    if system_path is None:
        if controller not in CONTROLLERS:
            raise SystemDescriptionError(f"--controller {controller!r}: unknown{did_you_mean(controller, CONTROLLERS)}; "
                                         f"known: {', '.join(CONTROLLERS)}")
        system_path = CONTROLLER_SYSTEMS[controller]
    if str(system_path).lower().endswith(".ssp"):
        from cosim.system.ssp import load_ssp

        system = load_ssp(system_path)
    else:
        system = load_system(system_path)
    preset = CONTROLLERS.get(controller)
    if preset is not None and preset.fmu is not None and system_path == CONTROLLER_SYSTEMS[controller]:
        system = system.with_fmu("controller", preset.fmu, f"--controller {controller}")
    texts = _start_values(list(assignments))
    starts = {key: parse_value(value, key) for key, value in texts.items()}
    origins = {key: f"--set {key}={value}" for key, value in texts.items()}
    if scenario is not None:
        if scenario not in SCENARIO_NAMES:
            raise SystemDescriptionError(f"unknown scenario {scenario!r}{did_you_mean(scenario, SCENARIO_NAMES)}; "
                                         f"known: {', '.join(SCENARIO_NAMES)}")
        names = [c.name for c in system.components]
        if "ground" not in names:
            raise SystemDescriptionError(f"{system.source}: no 'ground' component to take the scenario {scenario!r}")
        starts = {"ground.scenario": scenario, **starts}
        origins.setdefault("ground.scenario", f"scenario {scenario!r}")
    check_scenario_value(system, starts, origins)
    if starts:
        system = system.with_start_values(starts, origins)
    for instance, path in _fmu_swaps(list(fmu_overrides)).items():
        try:
            system = system.with_fmu(instance, str(Path(path).expanduser().resolve()) if not path.startswith("builtin:") else path,
                                     f"--fmu {instance}={path}")
        except KeyError:
            raise SystemDescriptionError(
                f"--fmu {instance}={path}: no component {instance!r}; components: {', '.join(c.name for c in system.components)}"
            ) from None
    plant = next((c for c in system.components if c.name == "plant"), None)
    try:
        period = nominal_from_start_values(dict(plant.start) if plant else {}).period
    except ValueError as error:
        raise SystemDescriptionError(str(error)) from None
    if stop_time is None and system.experiment.stop is None:
        stop_time = 3.0 * period
    system = system.with_experiment(step=step_size, stop=stop_time, coupling=coupling)
    system = date_measurements(system, system.experiment.coupling)
    if plant is not None and system.experiment.step > period:
        # Not wrong for FMI, but a step longer than a whole hop skips touchdowns and liftoffs
        # alike: almost surely a typo (5 for 5e-3), so it is refused rather than run.
        said = f"--step-size {step_size:g}" if step_size is not None else f"{system.source}: [experiment] step"
        raise SystemDescriptionError(f"{said}: a communication step of {system.experiment.step:g} s is longer than a whole "
                                     f"hop (the nominal period is {period:.4g} s); the controller would act once a hop at most")
    return system


# The predictive law's FMU and the parameter that tells it its measurements come a step late.
PREDICTIVE_FMU = "builtin:PredictiveController"
DELAY_PARAMETER = "measurement_delay_steps"


def date_measurements(system: SystemSpec, coupling: str) -> SystemSpec:
    """``system`` with ``measurement_delay_steps = 1`` on every predictive-law component that does
    not set it, when ``coupling`` hands each component the outputs of the previous point (Jacobi,
    and the parallel container of ``export-fmu``): the law then predicts its measurements to the
    present instead of taking them for current."""
    if coupling != "jacobi":
        return system
    starts = {f"{c.name}.{DELAY_PARAMETER}": 1 for c in system.components
              if c.fmu == PREDICTIVE_FMU and DELAY_PARAMETER not in c.start}
    if not starts:
        return system
    return system.with_start_values(starts, {key: "the jacobi coupling (measurements one step late)" for key in starts})


def nominal_from_start_values(plant_start: dict) -> NominalHopper:
    """The nominal hopper that a plant's start values describe (MODEL.md defaults elsewhere).

    Used by the command line to put the default stop time at three nominal periods; invalid
    values raise ``ValueError`` naming the parameter.
    """
    names = set(PlantParameters.field_names())
    plant = PlantParameters(**{k: v for k, v in plant_start.items() if k in names})
    return NominalHopper(plant.body_mass, plant.gravity, plant.spring_stiffness, plant.leg_rest_length,
                         plant.initial_body_height)
