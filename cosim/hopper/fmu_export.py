"""A whole system as one co-simulation FMU (an FMU container), for tools that import one FMU.

Built with fmu-manipulation-toolbox's container (``fmucontainer``), chosen by measurement
over fmpy's ``container_fmu`` (0.1.0): on the undisturbed, drop and soft runs its container
in parallel mode steps exactly as our Jacobi coupling (body height within 2e-15 m of the
master's, measured 2026-12-15), while fmpy's rejects FMI 2 type names in its own
configuration writer and, patched, stepped as neither of our couplings (6e-6 m from
Gauss-Seidel, 2.4e-3 m from Jacobi).

The container's variables are named as our results are: every parameter ``inst.var`` (start
values from the system), every output ``inst.var``. The ground's scenario is given as the
Integer ``ground.scenario_number`` too, because several importers (this container included)
carry String parameters poorly.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from pathlib import Path

from cosim.errors import SystemDescriptionError
from cosim.files import write_atomically
from cosim.hopper.scenarios import SCENARIO_NAMES as GROUND_SCENARIOS
from cosim.scratch import scratch_folder
from cosim.system.spec import SystemSpec

__all__ = ["export_fmu", "whole_step_stop", "SCENARIO_NUMBERS", "CONTAINER_COUPLING"]

# The Integer form of the Ground FMU's scenario: its scenario_number is the index in its table.
SCENARIO_NUMBERS = {name: number for number, name in enumerate(GROUND_SCENARIOS)}
# How the container steps: all components from the values of the last communication point.
CONTAINER_COUPLING = "jacobi"


def _configuration(system: SystemSpec, components: dict, name: str) -> dict:
    """The container's JSON description: FMUs named by instance, links, outputs and start values."""
    starts = []
    for spec in system.components:
        values = dict(spec.start)
        if spec.name == "ground" and isinstance(values.get("scenario"), str) and "scenario_number" in components["ground"].variables:
            # The number carries the scenario; the String stays at its default (the container
            # writes String starts with a stray newline into its model description).
            values["scenario_number"] = SCENARIO_NUMBERS[values.pop("scenario")]
        for variable, value in values.items():
            starts.append([f"{spec.name}.fmu", variable, _start_text(value)])
    outputs = [[f"{instance}.fmu", info.name, f"{instance}.{info.name}"]
               for instance, component in components.items() for info in component.variables.values()
               if info.causality == "output"]
    links = [[f"{c.source_instance}.fmu", c.source_variable, f"{c.target_instance}.fmu", c.target_variable]
             for c in system.connections]
    return {"name": name, "step_size": system.experiment.step, "mt": False, "sequential": False,
            "auto_link": False, "auto_input": False, "auto_output": False, "auto_local": False, "auto_parameter": True,
            "fmu": [f"{spec.name}.fmu" for spec in system.components], "link": links, "output": outputs, "start": starts}


def _start_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def export_fmu(system: SystemSpec, output: str | Path, build_dir: Path | None = None,
               self_contained: bool = False) -> tuple[Path, list[str]]:
    """Write ``system`` as one co-simulation FMU at ``output`` (atomically): FMI 3.0 when every
    FMU in it is FMI 3.0 (``--fmi-version 3``), else FMI 2.0; ``self_contained``: our Python
    FMUs in it carry their CPython.

    Returns the path and the notes to show the user (for example that the container steps
    as Jacobi when the system asks for Gauss-Seidel).

    Raises
    ------
    SystemDescriptionError
        When the system does not check (the checks a run makes), uses what the container
        cannot do (multi-rate components, scaled connections), or the container build fails.
    """
    from cosim.fmi.builtin import fmi2_name
    from cosim.hopper.measurements import ADAPTIVE_FMU, date_measurements
    from cosim.system.wiring import check_system, open_components

    adaptive = [spec.name for spec in system.components if fmi2_name(spec.fmu) == ADAPTIVE_FMU]
    if adaptive:
        raise SystemDescriptionError(f"the adaptive law ({', '.join(adaptive)}) in one FMU: the container steps its parts as the "
                                     f"{CONTAINER_COUPLING} coupling, so the law's measurements would come one step late, which "
                                     "its estimators cannot date; hand the system on with export-ssp instead, or export the "
                                     "predictive law")
    system = date_measurements(system, CONTAINER_COUPLING)
    recorded = [spec.name for spec in system.components if spec.fmu.startswith("data:")]
    if recorded:
        raise SystemDescriptionError(f"{system.source}: {', '.join(recorded)} is recorded data, which the container "
                                     "cannot hold (it holds FMUs); export the system with an FMU in its place")
    components = open_components(system, build_dir, self_contained)
    check_system(system, components, "declaration")  # the container's Jacobi orders no loop
    problems = [f"component {spec.name!r}: step_multiple = {spec.step_multiple}; the container steps every component "
                f"at the system's step" for spec in system.components if spec.step_multiple != 1]
    problems += [f"connection {c.source} -> {c.target}: factor/offset; the container links values unscaled"
                 for c in system.connections if (c.factor, c.offset) != (1.0, 0.0)]
    if problems:
        raise SystemDescriptionError([f"{system.source}: {p}" for p in problems])
    # The container's interface in its parts' version: an FMI 2 container cannot expose the
    # Booleans of FMI 3 parts (the toolbox refuses their type), an FMI 3 one carries everything.
    versions = {getattr(getattr(components[spec.name], "description", None), "fmiVersion", "2.0") for spec in system.components}
    version = 3 if versions == {"3.0"} else 2
    notes = []
    if system.experiment.stop is not None and whole_step_stop(system) != system.experiment.stop:
        notes.append(f"the container steps in whole steps of {system.experiment.step:g} s: its default stop time is "
                     f"{whole_step_stop(system)!r} s, the last whole step before {system.experiment.stop!r} s")
    isolated = [spec.name for spec in system.components if spec.isolate]
    if isolated:
        notes.append(f"{', '.join(isolated)}: isolate is not kept: the container loads every FMU into the importing "
                     f"tool's process (export-ssp keeps it)")
    if system.experiment.coupling != CONTAINER_COUPLING:
        notes.append(f"the container steps as the {CONTAINER_COUPLING} coupling, not {system.experiment.coupling}: "
                     f"compare it with 'run --coupling {CONTAINER_COUPLING}'")
    output = Path(output)
    folder = scratch_folder("container")
    try:
        for spec in system.components:
            shutil.copyfile(components[spec.name].path, folder / f"{spec.name}.fmu")
        description = folder / "container.json"
        description.write_text(json.dumps(_configuration(system, components, output.name), indent=1))
        _build(description, folder, version)
        write_atomically(output, _finished((folder / output.name).read_bytes(), system, version))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return output, notes


def whole_step_stop(system: SystemSpec) -> float:
    """The system's stop time rounded down to a whole number of steps [s].

    The container steps its FMUs at a fixed internal step, so unlike ``hopper-cosim run`` it
    cannot shorten the last step to land on a stop time that the step does not divide.
    """
    experiment = system.experiment
    steps = math.floor((experiment.stop - experiment.start) / experiment.step + 1e-9)
    return experiment.start + steps * experiment.step


def _finished(fmu: bytes, system: SystemSpec, version: int = 2) -> bytes:
    """The container with its link buffers renamed ``links.inst.var`` and the system's own
    experiment as its default experiment.

    The container keeps each linked value in a local variable named as the output it copies
    (``plant.motor_angle``), the very name the exposed output has, so fmpy's validation fails
    on a duplicate name. The container's own configuration refers to variables by value
    reference only (``resources/container.txt``), so renaming the locals changes nothing else.
    The toolbox takes the default experiment from the first FMU; the system's stop time (three
    nominal periods, not the plant FMU's rounded one) makes ``fmpy simulate`` end where
    ``hopper-cosim run`` ends.
    """
    import io
    import xml.etree.ElementTree as ET
    import zipfile

    source = zipfile.ZipFile(io.BytesIO(fmu))
    root = ET.fromstring(source.read("modelDescription.xml"))
    for variable in root.find("ModelVariables"):  # ScalarVariable in FMI 2, one element per type in FMI 3
        if variable.get("causality") == "local":
            variable.set("name", f"links.{variable.get('name')}")
    experiment = root.find("DefaultExperiment")
    if experiment is None:
        experiment = ET.SubElement(root, "DefaultExperiment")
    experiment.set("startTime", repr(system.experiment.start))
    if system.experiment.stop is not None:
        experiment.set("stopTime", repr(whole_step_stop(system)))
    experiment.set("stepSize", repr(system.experiment.step))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as result:
        for item in source.infolist():
            if item.filename == DOCUMENTATION:
                continue
            data = ET.tostring(root, encoding="utf-8", xml_declaration=True) if item.filename == "modelDescription.xml" \
                else source.read(item.filename)
            result.writestr(item, data)
        result.writestr(DOCUMENTATION, _documentation(system, version))
    return buffer.getvalue()


DOCUMENTATION = "documentation/index.html"


def _documentation(system: SystemSpec, version: int = 2) -> str:
    """The container's page: its fixed internal step, and what an importer sees at other steps."""
    step = system.experiment.step
    names = ", ".join(f"{spec.name} ({spec.fmu.removeprefix('builtin:')})" for spec in system.components)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>Hopper: one FMU of a hopper-cosim system</title></head><body>
<h1>Hopper</h1>
<p>A hopper-cosim system as one FMI {version}.0 co-simulation FMU: {names}, coupled as Jacobi (every FMU
steps from the values of the last communication point).</p>
<p><b>Its step is fixed: {step!r} s</b> (the default experiment's <code>stepSize</code>). Call
<code>fmi{version}DoStep</code> with that step or a multiple of it. A finer communication step (fmpy's
<code>--output-interval {step / 2!r}</code>, say) does not refine anything: the FMUs inside still step every
{step!r} s and the outputs are held in between, so every other sample repeats the one before.</p>
<p>Its stop time is the last whole step, {whole_step_stop(system)!r} s by default.</p>
</body></html>
"""


def _build(description: Path, folder: Path, version: int = 2) -> None:
    from fmu_manipulation_toolbox.assembly import Assembly, AssemblyError
    from fmu_manipulation_toolbox.container import FMUContainerError

    toolbox = logging.getLogger("fmu_manipulation_toolbox")
    level, toolbox.level = toolbox.level, logging.ERROR  # its notes on unconnected outputs are for its own CLI
    try:
        Assembly(description, fmu_directory=folder).make_fmu(fmi_version=version)
    except (AssemblyError, FMUContainerError) as error:
        raise SystemDescriptionError(f"building the container failed: {error}") from None
    finally:
        toolbox.level = level
