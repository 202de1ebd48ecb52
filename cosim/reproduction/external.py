"""A controller of the user's in the reproduction, judged beside ours.

``reproduce --fmu controller=PATH`` swaps the user's FMU into the shipped system of the thesis
law; ``reproduce --system FILE`` takes a hopper system of their own (TOML or SSP, another tool's
controller in it). Either way its co-simulation runs go through the same scenarios, claims,
figures, step sweep and report as ours. What needs our monolithic reference (its column of
the claims, the co-simulation-versus-reference errors) cannot be had for a law we do not know:
the report says so, :data:`NOT_AVAILABLE`, rather than print a number.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cosim.errors import SystemDescriptionError
from cosim.system.spec import SystemSpec

__all__ = ["ExternalController", "external_controller", "NOT_AVAILABLE", "NEEDED_OUTPUTS"]

NOT_AVAILABLE = "not available for an external controller"
# What the metrics, claims and figures read of a run (cosim.analysis, cosim.reproduction.figures).
NEEDED_OUTPUTS = (
    "plant.body_height", "plant.body_velocity", "plant.spring_force", "plant.spring_deflection", "plant.spring_power",
    "plant.motor_angle", "plant.motor_velocity", "plant.motor_power", "plant.motor_work", "plant.applied_motor_torque",
    "plant.in_contact", "plant.stance_peak_force", "plant.last_apex_height", "plant.last_apex_time",
    "plant.actuator_length", "plant.actuator_out_of_travel", "plant.body_below_ground", "plant.spring_bottomed",
    "ground.ground_height", "ground.ground_compliance",
)


@dataclass(frozen=True)
class ExternalController:
    """The user's controller: FMU swaps into the thesis law's shipped system, or a system file.

    Attributes
    ----------
    label : str
        What the report, the figures and ``metrics.json`` call it: the controller's file name
        (``HoldController.fmu``), else the system file's name with its swaps.
    fmus : tuple of str
        ``INST=PATH`` swaps, as ``--fmu`` gives them.
    system : Path or None
        A system file of the user's (``--system``), else the shipped system of the thesis law.
    """

    label: str
    fmus: tuple[str, ...] = ()
    system: Path | None = None

    def system_for(self, scenario: str | None, step_size: float, fmi_version: str = "2") -> SystemSpec:
        """The system of one reproduction run: ``scenario`` (None: the file's) at ``step_size``
        [s], three nominal periods of its plant from its start, as our runs."""
        from cosim.hopper.systems import prepare_system

        return prepare_system(scenario, "force", self.system, step_size, fmu_overrides=list(self.fmus), hops=3,
                              fmi_version=fmi_version)

    def as_dict(self) -> dict:
        """For ``metrics.json``'s settings."""
        return {"label": self.label, "fmus": list(self.fmus), "system": None if self.system is None else str(self.system)}


def external_controller(fmus: list[str], system: str | None, taken: tuple[str, ...] = ()) -> ExternalController | None:
    """The ``--fmu`` swaps and ``--system`` of ``reproduce`` as one external controller (None
    without either), checked now: the system loads, wires, and has every output the
    reproduction reads.

    Raises
    ------
    SystemDescriptionError
        For a malformed swap, a system that does not check, a missing output (each named), or a
        label that is one of ``taken`` (our controllers' names).
    """
    from cosim.errors import did_you_mean
    from cosim.studies.system_runs import outputs_of
    from cosim.system.assignments import parse_fmu_swaps

    if not fmus and system is None:
        return None
    swaps = parse_fmu_swaps(fmus)
    if system is None and "controller" not in swaps:
        raise SystemDescriptionError("reproduce: --fmu judges a controller of yours beside ours: swap the controller "
                                     "(--fmu controller=PATH), or give a hopper system of your own with --system FILE")
    named = [f"{instance}={Path(path).name}" for instance, (path, _) in swaps.items() if instance != "controller"]
    first = Path(swaps["controller"][0]).name if "controller" in swaps else Path(system).name
    label = ", ".join([first, *named])
    if label in taken:
        raise SystemDescriptionError(f"--fmu {label}: the name of one of our controllers; rename the file")
    external = ExternalController(label, tuple(f"{i}={path}" for i, (path, _) in swaps.items()),
                                  None if system is None else Path(system))
    # The file's own scenario first: a system that is no hopper is told what it lacks, not that
    # it has no ground to take a scenario; then the scenarios each run takes.
    available = outputs_of(external.system_for(None, 1e-3))
    given = f"--system {system}" if system is not None else " ".join(f"--fmu {text}" for text in fmus)
    missing = [f"{given}: the system has no output {name}, which the reproduction reads{did_you_mean(name, available)}"
               for name in NEEDED_OUTPUTS if name not in available]
    if missing:
        raise SystemDescriptionError(missing)
    for scenario in ("undisturbed", "drop", "soft"):
        external.system_for(scenario, 1e-3)
    return external
