"""From command-line words to a ready system: scenario, controller, overrides, time grid."""

from __future__ import annotations

import math
from pathlib import Path

from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.system.spec import SHIPPED_SYSTEMS, SystemSpec, load_system

__all__ = ["CONTROLLER_SYSTEMS", "parse_value", "prepare_system", "SCENARIO_NAMES"]

CONTROLLER_SYSTEMS = {"passive": SHIPPED_SYSTEMS["passive"], "force": SHIPPED_SYSTEMS["force"],
                      "force-c": SHIPPED_SYSTEMS["force"], "force-c3": SHIPPED_SYSTEMS["force"]}
# Controllers that are the force system with another controller FMU: one path, nothing else.
CONTROLLER_FMUS = {"force-c": "builtin:ForceControllerC", "force-c3": "builtin:ForceControllerC3"}
SCENARIO_NAMES = ("undisturbed", "drop", "soft", "random")


def parse_value(text: str):
    """A ``--set`` value: ``true``/``false``, an integer, a finite float, else the string itself."""
    lowered = text.strip().lower()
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
        raise SystemDescriptionError(f"value {text!r} is not finite")
    return value


def _assignments(pairs: list[str], option: str) -> dict[str, str]:
    result, problems = {}, []
    for text in pairs:
        key, sep, value = text.partition("=")
        if not sep or "." not in key and option == "--set":
            problems.append(f"{option} {text!r}: expected {'instance.variable' if option == '--set' else 'instance'}=VALUE")
            continue
        result[key.strip()] = value.strip()
    if problems:
        raise SystemDescriptionError(problems)
    return result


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
        ``passive``, ``force`` or ``force-c`` (the force system with the C controller FMU): which
        shipped system to use when ``system_path`` is None.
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
        if controller not in CONTROLLER_SYSTEMS:
            raise SystemDescriptionError(f"--controller {controller!r}: unknown{did_you_mean(controller, CONTROLLER_SYSTEMS)}; "
                                         f"known: {', '.join(CONTROLLER_SYSTEMS)}")
        system_path = CONTROLLER_SYSTEMS[controller]
    if str(system_path).lower().endswith(".ssp"):
        from cosim.system.ssp import load_ssp

        system = load_ssp(system_path)
    else:
        system = load_system(system_path)
    if controller in CONTROLLER_FMUS and system_path == CONTROLLER_SYSTEMS[controller]:
        system = system.with_fmu("controller", CONTROLLER_FMUS[controller])
    starts = {key: parse_value(value) for key, value in _assignments(list(assignments), "--set").items()}
    if scenario is not None:
        if scenario not in SCENARIO_NAMES:
            raise SystemDescriptionError(f"unknown scenario {scenario!r}{did_you_mean(scenario, SCENARIO_NAMES)}; "
                                         f"known: {', '.join(SCENARIO_NAMES)}")
        names = [c.name for c in system.components]
        if "ground" not in names:
            raise SystemDescriptionError(f"{system.source}: no 'ground' component to take the scenario {scenario!r}")
        starts = {"ground.scenario": scenario, **starts}
    if starts:
        system = system.with_start_values(starts)
    for instance, path in _assignments(list(fmu_overrides), "--fmu").items():
        try:
            system = system.with_fmu(instance, str(Path(path).expanduser().resolve()) if not path.startswith("builtin:") else path)
        except KeyError:
            raise SystemDescriptionError(
                f"--fmu {instance}={path}: no component {instance!r}; components: {', '.join(c.name for c in system.components)}"
            ) from None
    if stop_time is None and system.experiment.stop is None:
        from cosim.analysis.cases import nominal_from_start_values

        plant = next((c for c in system.components if c.name == "plant"), None)
        try:
            stop_time = 3.0 * nominal_from_start_values(dict(plant.start) if plant else {}).period
        except ValueError as error:
            raise SystemDescriptionError(str(error)) from None
    return system.with_experiment(step=step_size, stop=stop_time, coupling=coupling)
