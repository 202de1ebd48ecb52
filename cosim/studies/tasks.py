"""One co-simulation run of a sweep, as a picklable task any worker runs with the FMUs it was sent."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from cosim.analysis.metrics import compute_metrics
from cosim.analysis.physical import invalid_durations
from cosim.engine.master import Master
from cosim.errors import CosimError
from cosim.hopper.model import nominal_from_start_values
from cosim.hopper.systems import prepare_system

__all__ = ["CosimTask", "CosimOutcome", "run_cosim_task", "run_task", "task_system", "lost_run", "failure_text", "KEPT_COLUMNS",
           "swap_name", "bundled_swaps", "controller_label"]

# The plant columns a trajectory keeps when a task asks for it (what the metrics read).
KEPT_COLUMNS = ("plant.body_height", "plant.spring_force", "plant.motor_angle", "plant.in_contact", "plant.motor_power", "plant.motor_work",
         "plant.applied_motor_torque", "plant.spring_power", "plant.spring_deflection", "plant.body_velocity",
         "plant.stance_peak_force", "plant.touchdown_count", "plant.last_touchdown_time", "plant.liftoff_count",
         "plant.last_liftoff_time", "plant.apex_count", "plant.last_apex_time", "plant.last_apex_height")


@dataclass(frozen=True)
class CosimTask:
    """One co-simulation run of a sweep (picklable, so it can go to any worker).

    ``sensors`` puts the Sensors FMU in (``--sensors``); ``fmus`` swaps components for FMUs
    shipped with the bundle, as ``(instance, file name in the bundle)``; ``fmi_version`` is the
    version of our Python FMUs (``--fmi-version``). ``system``, the name in the bundle of a hopper
    SSP of the user's (``--system``), runs in place of the shipped system of ``controller``.
    """

    scenario: str
    controller: str
    step_size: float
    coupling: str = "gauss-seidel"
    assignments: tuple[str, ...] = ()
    stop_time: float | None = None
    keep_trajectory: bool = False
    label: tuple = ()
    sensors: bool = False
    fmus: tuple[tuple[str, str], ...] = ()
    fmi_version: str = "2"
    system: str | None = None


@dataclass
class CosimOutcome:
    """What a worker sends back: metrics, wall time, optionally the plant's trajectory."""

    task: CosimTask
    metrics: dict = field(default_factory=dict)
    wall_time: float = float("nan")
    trajectory: dict | None = None
    error: str | None = None


def swap_name(instance: str, path: Path) -> str:
    """The name in a bundle of the FMU file swapped into ``instance`` (``--fmu``)."""
    return f"swap-{instance}-{Path(path).name}"


def bundled_swaps(paths: dict[str, str | Path]) -> tuple[tuple[tuple[str, str], ...], dict[str, Path]]:
    """``--fmu`` swaps ``{instance: path}`` as tasks name them (``CosimTask.fmus``), and the files
    by those names, for the bundle (:func:`cosim.studies.executors.bundle_fmus`)."""
    resolved = {instance: Path(path).expanduser().resolve() for instance, path in paths.items()}
    named = tuple((instance, swap_name(instance, path)) for instance, path in resolved.items())
    return named, {name: resolved[instance] for instance, name in named}


def controller_label(controller: str, fmus: tuple[tuple[str, str], ...]) -> str:
    """What a study's table calls the controller of runs with ``fmus`` swapped in: the file
    given for the controller itself, else the shipped controller with the other swaps."""
    swapped = [f"{instance}={name.removeprefix(f'swap-{instance}-')}" for instance, name in fmus]
    return ", ".join(([] if any(instance == "controller" for instance, _ in fmus) else [controller]) + swapped)


def task_system(task: CosimTask, fmu_folder: Path | None):
    """The system ``task`` runs, its FMUs taken from ``fmu_folder`` (no build, no shared directory)."""
    swaps = [f"{instance}={Path(fmu_folder) / name}" for instance, name in task.fmus]
    file = Path(fmu_folder or ".") / task.system if task.system is not None else None
    system = prepare_system(task.scenario, task.controller, file, step_size=task.step_size, stop_time=task.stop_time,
                            coupling=task.coupling, assignments=list(task.assignments), fmu_overrides=swaps, sensors=task.sensors,
                            fmi_version=task.fmi_version)
    for component in system.components:
        if component.fmu.startswith("builtin:"):
            system = system.with_fmu(component.name, str(Path(fmu_folder) / f"{component.fmu[8:]}.fmu"))
    return system


def run_task(task: CosimTask, fmu_folder: Path | None):
    """``(system, result, wall time [s])`` of one task's run."""
    system = task_system(task, fmu_folder)
    started = time.perf_counter()
    result = Master(system).run()
    return system, result, time.perf_counter() - started


def run_cosim_task(task: CosimTask, fmu_folder: Path) -> CosimOutcome:
    """Run one task with the FMUs in ``fmu_folder`` (no build, no shared directory)."""
    try:
        system, result, wall = run_task(task, fmu_folder)
        plant = next(c for c in system.components if c.name == "plant")
        nominal = nominal_from_start_values(dict(plant.start))
        metrics = compute_metrics(result, nominal, float(plant.start.get("motor_torque_limit", 25.0)))
    except (CosimError, ValueError) as error:
        return CosimOutcome(task, error=failure_text(error))
    trajectory = None
    if task.keep_trajectory:
        trajectory = {"time": result.time, **{name: result[name] for name in KEPT_COLUMNS if name in result.columns}}
    summary = metrics.as_dict() | {"hops": [vars(h) for h in metrics.hops], "invalid": invalid_durations(result)}
    return CosimOutcome(task, summary, wall, trajectory)


def failure_text(error: Exception) -> str:
    """One line for a failed run's table cell: the failure, and the FMU's last error message
    when it logged one (``status 2`` alone says nothing of why)."""
    text = str(error).splitlines()[0]
    logged = [line for line in getattr(error, "log", []) if line.startswith(("[error]", "[fatal]"))]
    return f"{text} ({logged[-1]})" if logged else text


def lost_run(task: CosimTask, reason: str) -> CosimOutcome:
    """The outcome of a task whose worker process died on every attempt: a failed run, with why."""
    return CosimOutcome(task, error=reason)
