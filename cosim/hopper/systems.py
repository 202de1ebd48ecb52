"""The system a command's words describe: a controller or a system file, a scenario, ``--set``,
``--fmu`` and experiment options, made into one :class:`~cosim.system.overrides.Overrides` and
applied once.

Every command that runs the hopper (``run``, ``sweep``, ``export-ssp``, ``export-fmu``,
``reproduce``) goes through :func:`prepare_system`.
"""

from __future__ import annotations

from pathlib import Path

from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.fmi.builtin import fmi2_name, fmi3_twin
from cosim.hopper.measurements import measurement_dating
from cosim.hopper.model import nominal_from_start_values
from cosim.hopper.scenarios import check_ground_reach, check_scenario_name, check_scenario_value
from cosim.hopper.sensors import SENSORS_INSTANCE, with_sensors
from cosim.system.assignments import parse_fmu_swaps, parse_start_values
from cosim.system.controllers import CONTROLLER_SYSTEMS, CONTROLLERS
from cosim.system.overrides import Overrides
from cosim.system.spec import SystemSpec, load_system

__all__ = ["prepare_system"]


def _load(system_path: str | Path) -> SystemSpec:
    if str(system_path).lower().endswith(".fmu"):
        raise SystemDescriptionError(f"--system {system_path}: a system is a .toml or .ssp file; an FMU goes to "
                                     f"--fmu INSTANCE={system_path} (to swap it into a system)")
    if str(system_path).lower().endswith(".ssp"):
        from cosim.system.ssp import load_ssp

        return load_ssp(system_path)
    return load_system(system_path)


def _command_line_overrides(system: SystemSpec, system_path, scenario: str | None, controller: str,
                            assignments: list[str], fmu_overrides: list[str], isolate: tuple[str, ...] = (),
                            fmi_version: str = "2") -> Overrides:
    """What the words say, before anything derived from them: the controller's FMU, the FMI
    version of our Python FMUs, the scenario, ``--set`` values and ``--fmu`` swaps, each with
    what the user typed."""
    fmus = {}
    preset = CONTROLLERS.get(controller)
    if preset is not None and preset.fmu is not None and system_path == CONTROLLER_SYSTEMS[controller]:
        fmus["controller"] = (preset.fmu, f"--controller {controller}")
    if fmi_version == "3":  # every builtin: Python FMU as its FMI 3 twin; an --fmu below still wins
        for component in system.components:
            reference, origin = fmus.get(component.name, (component.fmu, ""))
            twin = fmi3_twin(reference)
            if twin is not None:
                fmus[component.name] = (twin, f"{origin} --fmi-version 3".strip())
    elif fmi_version != "2":
        raise SystemDescriptionError(f"--fmi-version {fmi_version!r}: a run takes 2 or 3 (the FMI version of our Python FMUs)")
    typed = parse_start_values(list(assignments))
    starts = dict(typed)
    if scenario is not None:
        check_scenario_name(scenario)
        if "ground" not in [c.name for c in system.components]:
            raise SystemDescriptionError(f"{system.source}: no 'ground' component to take the scenario {scenario!r}")
        # The scenario first, so that a --set ground.scenario given too takes its place and wins.
        starts = {"ground.scenario": typed.get("ground.scenario", (scenario, f"scenario {scenario!r}")), **typed}
    check_scenario_value(system, {key: value for key, (value, _) in starts.items()},
                         {key: origin for key, (_, origin) in starts.items()})
    for instance, (path, origin) in parse_fmu_swaps(list(fmu_overrides)).items():
        fmus[instance] = (path if path.startswith("builtin:") else str(Path(path).expanduser().resolve()), origin)
    return Overrides(fmus, starts, isolate={name: f"--isolate {name}" for name in isolate})


def prepare_system(
    scenario: str | None,
    controller: str = "force",
    system_path: str | Path | None = None,
    step_size: float | None = None,
    stop_time: float | None = None,
    coupling: str | None = None,
    assignments: list[str] = (),
    fmu_overrides: list[str] = (),
    tolerance: float | None = None,
    order: tuple[str, ...] | None = None,
    isolate: tuple[str, ...] = (),
    sensors: bool = False,
    hops: int | None = None,
    fmi_version: str = "2",
) -> SystemSpec:
    """The system a ``run`` command describes.

    Parameters
    ----------
    scenario : str or None
        Sets ``ground.scenario`` (undisturbed, drop, soft, random); None keeps the file's.
    controller : str
        A key of :data:`~cosim.system.controllers.CONTROLLERS`: which shipped system (and
        controller FMU) to use when ``system_path`` is None.
    system_path : path, optional
        A system file of one's own (TOML or SSP).
    step_size, stop_time : float, optional
        Override the experiment [s]; the default stop time is three nominal periods of the
        plant's start values after the start time.
    coupling : str, optional
        ``gauss-seidel`` or ``jacobi``.
    assignments : list of str
        ``instance.variable=value`` start values.
    fmu_overrides : list of str
        ``instance=PATH``: swap a component's FMU (for example another controller).
    tolerance : float, optional
        Relative tolerance passed to every FMU at its setup (``--tolerance``).
    order : tuple of str, optional
        The Gauss-Seidel stepping order (``--order``), every instance once.
    isolate : tuple of str
        Instances whose FMU runs in a process of its own (``--isolate``).
    hops : int, optional
        Run this many nominal periods from the start time (``--hops``), instead of ``stop_time``.
    sensors : bool
        Put the Sensors FMU between the plant's measurements and the controller (``--sensors``;
        :mod:`cosim.hopper.sensors`); its errors are then set like any start value.
    fmi_version : str
        "2" (default) or "3" (``--fmi-version``): the version of the ``builtin:`` Python FMUs the
        system uses (``builtin:HopperPlant`` becomes ``builtin:HopperPlant3``); the C
        controllers, FMU files and ``--fmu`` swaps stay as they are.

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
    system = _load(system_path)
    if sensors:
        system = with_sensors(system)
    elif SENSORS_INSTANCE not in {c.name for c in system.components}:
        unplaced = [a for a in assignments if a.startswith(f"{SENSORS_INSTANCE}.")]
        if unplaced:
            raise SystemDescriptionError([f"--set {a}: this run has no Sensors FMU; add --sensors to put it before the controller"
                                          for a in unplaced])
    overrides = _command_line_overrides(system, system_path, scenario, controller, assignments, fmu_overrides, tuple(isolate),
                                        fmi_version)
    # Derived from the words and the file: the default stop time, then the dating of the
    # predictive law's measurements under the coupling that will run.
    plant = next((c for c in system.components if c.name == "plant"), None)
    try:
        nominal = nominal_from_start_values(overrides.start_of(plant) if plant else {})
        period = nominal.period
    except ValueError as error:
        raise SystemDescriptionError(str(error)) from None
    if hops is not None:
        if stop_time is not None:
            raise SystemDescriptionError(f"--hops {hops} and --stop-time {stop_time:g}: give one of them")
        stop_time = system.experiment.start + hops * period
    if stop_time is None and system.experiment.stop is None:
        # Three hops from the start, wherever the system starts.
        stop_time = system.experiment.start + 3.0 * period
    overrides = overrides.merged(Overrides(experiment={"step": step_size, "stop": stop_time, "coupling": coupling,
                                                       "tolerance": tolerance, "order": order}))
    overrides = overrides.merged(measurement_dating(system, overrides, coupling or system.experiment.coupling))
    ground = next((c for c in system.components if c.name == "ground" and fmi2_name(overrides.fmu_of(c)) == "builtin:Ground"), None)
    if plant is not None and ground is not None:
        check_ground_reach(nominal, overrides.start_of(ground), {key: origin for key, (_, origin) in overrides.starts.items()})
    system = system.with_overrides(overrides)
    if plant is not None and system.experiment.step > period:
        # Not wrong for FMI, but a step longer than a whole hop skips touchdowns and liftoffs
        # alike: almost surely a typo (5 for 5e-3), so it is refused rather than run.
        said = f"--step-size {step_size:g}" if step_size is not None else f"{system.source}: [experiment] step"
        raise SystemDescriptionError(f"{said}: a communication step of {system.experiment.step:g} s is longer than a whole "
                                     f"hop (the nominal period is {period:.4g} s); the controller would act once a hop at most")
    return system
