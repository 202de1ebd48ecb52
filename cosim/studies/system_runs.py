"""Any system as a study's task: ours, a TOML system of the user's FMUs, an SSP from another tool.

A study of the hopper knows its metrics. A study of any other system knows only its outputs.
The tasks here run a given system at a given step with given start values and send back the
outputs the study judges. The system's FMU files travel with the bundle
(:func:`cosim.studies.executors.bundle_fmus`), so a worker on another machine needs no path of
this one: :func:`shippable` renames every file the system names to its name in the bundle.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cosim.engine.master import Master
from cosim.errors import CosimError, SystemDescriptionError, did_you_mean
from cosim.system.spec import SystemSpec

__all__ = ["SystemTask", "SystemOutcome", "shippable", "run_system_task", "real_outputs", "outputs_of", "check_outputs"]

_BUILTIN, _DATA = "builtin:", "data:"


@dataclass(frozen=True)
class SystemTask:
    """One run of a system (picklable).

    Attributes
    ----------
    system : SystemSpec
        From :func:`shippable`: its files named as in the bundle.
    step_size : float or None
        The communication step [s]; None keeps the system's.
    start : tuple of (str, object)
        Start values ``("inst.var", value)`` over the system's.
    outputs : tuple of str
        The columns ``inst.var`` to send back.
    label : tuple
        What the study calls this run (its point, its case).
    """

    system: SystemSpec
    step_size: float | None = None
    start: tuple[tuple[str, object], ...] = ()
    outputs: tuple[str, ...] = ()
    label: tuple = ()


@dataclass
class SystemOutcome:
    """What a worker sends back: the sample times [s] and the outputs' values, or why it failed."""

    task: SystemTask
    time: np.ndarray | None = None
    values: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time: float = float("nan")
    error: str | None = None


def shippable(system: SystemSpec) -> tuple[SystemSpec, dict[str, Path]]:
    """``system`` with every FMU and data file it names renamed to a name of its own in a bundle,
    and those files by their names (``builtin:`` FMUs stay: every bundle has them).

    The copy has no folder of its own (an SSP's extraction stays with ``system``): a worker
    reads everything from the bundle.
    """
    files: dict[str, Path] = {}
    components = []
    for component in system.components:
        reference = system.resolve_fmu(component)
        if reference.startswith(_BUILTIN):
            components.append(component)
            continue
        data = reference.startswith(_DATA)
        path = Path(reference[len(_DATA):] if data else reference)
        name = f"system-{component.name}-{path.name}"
        files[name] = path
        components.append(replace(component, fmu=(_DATA + name) if data else name))
    return replace(system, components=tuple(components), base_dir=Path("."), workspace=None), files


def _in_folder(system: SystemSpec, folder: Path | None) -> SystemSpec:
    """The shipped system with its files in the worker's bundle folder."""
    components = []
    for component in system.components:
        fmu = component.fmu
        if fmu.startswith(_BUILTIN) and folder is not None:
            fmu = str(folder / f"{fmu[len(_BUILTIN):]}.fmu")
        elif fmu.startswith(_DATA):
            fmu = _DATA + str(Path(folder or ".") / fmu[len(_DATA):])
        elif not fmu.startswith(_BUILTIN):
            fmu = str(Path(folder or ".") / fmu)
        components.append(replace(component, fmu=fmu))
    return replace(system, components=tuple(components))


def run_system_task(task: SystemTask, fmu_folder: Path | None) -> SystemOutcome:
    """Run one task with the bundle in ``fmu_folder``; a failed run is an outcome with its error."""
    from cosim.studies.tasks import failure_text

    try:
        system = _in_folder(task.system, fmu_folder).with_experiment(step=task.step_size)
        if task.start:
            system = system.with_start_values(dict(task.start))
        started = time.perf_counter()
        result = Master(system).run()
        wall = time.perf_counter() - started
    except (CosimError, ValueError) as error:
        return SystemOutcome(task, error=failure_text(error))
    return SystemOutcome(task, np.asarray(result.time, dtype=float),
                         {name: np.asarray(result[name], dtype=float) for name in task.outputs}, wall)


_REAL = ("Real", "Float64", "Float32")


def real_outputs(system: SystemSpec) -> list[str]:
    """Every Real output of ``system`` as ``inst.var``, in the order of its components (each FMU
    opened to read its variables, none instantiated).

    Raises
    ------
    SystemDescriptionError
        Where the system does not check (its FMUs, its connections).
    """
    return outputs_of(system, _REAL)


def outputs_of(system: SystemSpec, types: tuple[str, ...] | None = None) -> list[str]:
    """Every output of ``system`` of one of ``types`` (FMI type names; None: any) as
    ``inst.var``, as :func:`real_outputs`."""
    master = Master(system if system.experiment.stop is not None else system.with_experiment(stop=system.experiment.start + 1.0))
    try:
        return [f"{name}.{variable.name}" for name, component in master.components.items()
                for variable in component.variables.values()
                if variable.causality == "output" and (types is None or variable.type in types)]
    finally:
        master.close()


def check_outputs(asked: list[str], available: list[str], option: str = "--outputs") -> None:
    """Every name in ``asked`` is one of ``available``; else one error naming each that is not.

    Raises
    ------
    SystemDescriptionError
        With one line per unknown output and its nearest known name.
    """
    problems = [f"{option} {name}: the system has no Real output of that name{did_you_mean(name, available)}"
                for name in asked if name not in available]
    if problems:
        raise SystemDescriptionError(problems + [f"its Real outputs: {', '.join(available)}"])
