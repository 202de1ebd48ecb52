"""SSP 1.0: export a system as an SSP archive, and read SSP archives made elsewhere.

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``. The SSD names the
components (with every parameter, input and output as a connector, units on Reals), the
connections (a factor or offset becomes an ``ssc:LinearTransformation``) and the start values
as an inline parameter binding (one ``ssv:ParameterSet`` named ``initialValues`` per
component), so that other engines (ecos, libcosim) run the system with our numbers. The
experiment goes in ``ssd:DefaultExperiment``; what SSP 1.0 has no field for (the base step,
coupling, order and tolerance; a component's tolerance, isolation and step multiple) in an
annotation of type ``org.hopper-cosim.experiment``.
"""

from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from cosim.errors import SystemDescriptionError
from cosim.fmi.archive import extract_archive
from cosim.system.spec import SystemSpec, parse_system
from toolchain.atomic import replace_atomically

__all__ = ["export_ssp", "load_ssp", "PARAMETER_SET", "NAMESPACES"]

NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
PARAMETER_SET = "initialValues"
ANNOTATION = "org.hopper-cosim.experiment"
for _prefix, _uri in NAMESPACES.items():
    ET.register_namespace(_prefix, _uri)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{tag}"


def _type_element(parent: ET.Element, prefix: str, kind: str, unit: str | None = None, value=None) -> None:
    attributes = {}
    if value is not None:
        attributes["value"] = ("true" if value else "false") if kind == "Boolean" else (repr(float(value)) if kind == "Real" else str(value))
    if unit and kind == "Real":
        attributes["unit"] = unit
    ET.SubElement(parent, _q(prefix, kind), attributes)


def export_ssp(system: SystemSpec, output: str | Path, build_dir: Path | None = None, self_contained: bool = False,
               loop_rule: str | None = None) -> Path:
    """Write ``system`` as an SSP 1.0 archive at ``output`` (atomically) and return its path
    (``self_contained``: our Python FMUs in it carry their CPython).

    ``loop_rule`` is how the system's coupling orders an algebraic loop (``Coupling.loop_rule``,
    which ``export-ssp`` passes): given, the export also makes the order check a run of that
    coupling makes; None checks the FMUs and connections only, since an SSP carries no order
    and its importer steps it by its own algorithm.

    Raises
    ------
    SystemDescriptionError
        If an FMU cannot be read or the system does not check (same checks as a run).
    """
    from cosim.system.wiring import check_system, open_components

    recorded = [spec.name for spec in system.components if spec.fmu.startswith("data:")]
    if recorded:
        raise SystemDescriptionError(f"{system.source}: {', '.join(recorded)} is recorded data ({system.component(recorded[0]).fmu}), "
                                     "which an SSP cannot carry as a component other tools read; export the system with an FMU "
                                     "in its place")
    components = open_components(system, build_dir, self_contained)
    check_system(system, components, loop_rule)  # the checks a run makes, nothing instantiated
    output = Path(output)
    # Said in the file itself: an importer that applies a set only when told one's name (the ecos
    # command line) otherwise runs every component at its FMU's defaults, not this case.
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": Path(system.source).stem,
        "description": f"The start values of this case are the parameter set '{PARAMETER_SET}' of each component: apply it "
                       f"(ecos: --parameterSet {PARAMETER_SET}); without it the components start at their FMUs' defaults"})
    ssd_system = ET.SubElement(root, _q("ssd", "System"), {"name": Path(system.source).stem})
    elements = ET.SubElement(ssd_system, _q("ssd", "Elements"))
    sources = {}
    for spec in system.components:
        component = components[spec.name]
        fmu_path = component.path
        source = f"resources/{spec.name}_{fmu_path.name}"
        sources[source] = fmu_path
        element = ET.SubElement(elements, _q("ssd", "Component"),
                                {"name": spec.name, "source": source, "type": "application/x-fmu-sharedlibrary"})
        connectors = ET.SubElement(element, _q("ssd", "Connectors"))
        for info in component.variables.values():
            if info.causality not in ("input", "output", "parameter"):
                continue
            kind = "Integer" if info.type == "Enumeration" else info.type
            connector = ET.SubElement(connectors, _q("ssd", "Connector"), {"name": info.name, "kind": info.causality})
            _type_element(connector, "ssc", kind, info.unit)
        if spec.start:
            bindings = ET.SubElement(element, _q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = ET.SubElement(binding, _q("ssd", "ParameterValues"))
            parameter_set = ET.SubElement(values, _q("ssv", "ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
            parameters = ET.SubElement(parameter_set, _q("ssv", "Parameters"))
            for name, value in spec.start.items():
                info = component.variables[name]
                kind = "Integer" if info.type == "Enumeration" else info.type
                parameter = ET.SubElement(parameters, _q("ssv", "Parameter"), {"name": name})
                _type_element(parameter, "ssv", kind, info.unit, value)
    connections = ET.SubElement(ssd_system, _q("ssd", "Connections"))
    for connection in system.connections:
        element = ET.SubElement(connections, _q("ssd", "Connection"), {
            "startElement": connection.source_instance, "startConnector": connection.source_variable,
            "endElement": connection.target_instance, "endConnector": connection.target_variable,
        })
        if connection.factor != 1.0 or connection.offset != 0.0:
            ET.SubElement(element, _q("ssc", "LinearTransformation"),
                          {"factor": repr(connection.factor), "offset": repr(connection.offset)})
    experiment = system.experiment
    default = {"startTime": repr(float(experiment.start))}
    if experiment.stop is not None:
        default["stopTime"] = repr(float(experiment.stop))
    default_element = ET.SubElement(root, _q("ssd", "DefaultExperiment"), default)
    annotations = ET.SubElement(default_element, _q("ssd", "Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), {"type": ANNOTATION})
    ours = ET.SubElement(annotation, "Experiment", {"step": repr(float(experiment.step)), "coupling": experiment.coupling,
                                                    **({"order": " ".join(experiment.order)} if experiment.order else {}),
                                                    **({"tolerance": repr(experiment.tolerance)} if experiment.tolerance else {})})
    for spec in system.components:  # a tolerance of one FMU alone; an FMU hosted in a process of its own; a slower rate
        settings = {**({"tolerance": repr(spec.tolerance)} if spec.tolerance is not None else {}),
                    **({"isolate": "true"} if spec.isolate else {}),
                    **({"step_multiple": str(spec.step_multiple)} if spec.step_multiple != 1 else {})}
        if settings:
            ET.SubElement(ours, "Component", {"name": spec.name, **settings})
    ET.indent(root)

    def write(stream) -> None:
        with zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("SystemStructure.ssd", b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8"))
            for source, path in sources.items():
                archive.write(path, source)

    return replace_atomically(output, write)


def _value(element: ET.Element, where: str, problems: list[str]):
    for kind in ("Real", "Integer", "Boolean", "String", "Enumeration"):
        typed = element.find(_q("ssv", kind))
        if typed is None:
            continue
        raw = typed.get("value")
        try:
            if kind == "Real":
                return float(raw)
            if kind in ("Integer", "Enumeration"):
                return int(raw)
            if kind == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError
                return raw in ("true", "1")
            return raw if raw is not None else ""
        except (TypeError, ValueError):
            problems.append(f"{where}: {kind} value {raw!r} is not valid")
            return None
    problems.append(f"{where}: no ssv:Real, ssv:Integer, ssv:Boolean or ssv:String value")
    return None


def load_ssp(path: str | Path) -> SystemSpec:
    """Read an SSP 1.0 archive (ours or another tool's) as a :class:`SystemSpec`.

    The archive is checked and extracted into a temporary folder that lives as long as the
    returned system (its ``workspace``). Start values come from inline parameter bindings and
    from referenced ``.ssv`` files; connections keep their linear transformations.

    Raises
    ------
    SystemDescriptionError
        For an unsafe or broken archive, a missing or malformed SSD, or unsupported content,
        with every problem found.
    """
    path = Path(path)
    workspace, root = _extracted_ssd(path)
    root_dir = Path(workspace.name)
    where = f"{path}: SystemStructure.ssd"
    problems: list[str] = []
    system = _ssd_system(root, where, problems)
    components, connections = [], []
    if system is not None and not problems:
        components = _components(system, root_dir, where, problems)
        connections = _connections(system, where, problems)
    experiment = _experiment(root, components, where, problems)
    if problems:
        workspace.cleanup()
        raise SystemDescriptionError(problems)
    try:
        spec = parse_system({"components": components, "connections": connections, "experiment": experiment},
                            root_dir, str(path))
    except SystemDescriptionError:
        workspace.cleanup()
        raise
    from dataclasses import replace

    return replace(spec, workspace=workspace)


def _extracted_ssd(path: Path) -> tuple[tempfile.TemporaryDirectory, ET.Element]:
    """The archive extracted into a folder owned by the returned workspace, and its parsed SSD
    (the workspace is cleaned up when there is none, or it is not XML)."""
    folder = extract_archive(path, prefix="hopper-cosim-ssp-")
    workspace = tempfile.TemporaryDirectory(prefix="hopper-cosim-ssp-owner-")
    shutil.rmtree(workspace.name)
    shutil.move(str(folder), workspace.name)
    ssd = Path(workspace.name) / "SystemStructure.ssd"
    if not ssd.is_file():
        workspace.cleanup()
        raise SystemDescriptionError(f"{path}: not an SSP archive: no SystemStructure.ssd")
    try:
        return workspace, ET.parse(ssd).getroot()
    except ET.ParseError as error:
        workspace.cleanup()
        raise SystemDescriptionError(f"{path}: SystemStructure.ssd: not well-formed XML: {error}") from None


def _ssd_system(root: ET.Element, where: str, problems: list[str]) -> ET.Element | None:
    """The SSD's ssd:System, after checking the root and the version."""
    if root.tag != _q("ssd", "SystemStructureDescription"):
        problems.append(f"{where}: the root is {root.tag!r}, not ssd:SystemStructureDescription")
    elif root.get("version") != "1.0":
        problems.append(f"{where}: SSP version {root.get('version')!r} is not supported (1.0 only)")
    system = root.find(_q("ssd", "System"))
    if system is None and not problems:
        problems.append(f"{where}: no ssd:System")
    return system


def _components(system: ET.Element, root_dir: Path, where: str, problems: list[str]) -> list[dict]:
    """Each FMU component as a system table's entry: name, source and start values."""
    components = []
    for element in system.iterfind(f"{_q('ssd', 'Elements')}/{_q('ssd', 'Component')}"):
        name = element.get("name", "")
        if element.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
            problems.append(f"{where}: component {name!r} is of type {element.get('type')!r}; only FMUs are supported")
            continue
        start = {}
        for binding in element.iterfind(f"{_q('ssd', 'ParameterBindings')}/{_q('ssd', 'ParameterBinding')}"):
            start.update(_binding_values(binding, name, root_dir, where, problems))
        components.append({"name": name, "fmu": element.get("source", ""), "start": start})
    return components


def _binding_values(binding: ET.Element, name: str, root_dir: Path, where: str, problems: list[str]) -> dict:
    """The start values one parameter binding of component ``name`` gives, inline or from its
    ``.ssv`` file, with the binding's prefix taken off."""
    # A set outside ssd:ParameterValues is not SSP; read past, its values would be lost unsaid.
    strays = [child.tag.split("}")[-1] for child in binding
              if child.tag not in {_q("ssd", "ParameterValues"), _q("ssd", "ParameterMapping"), _q("ssc", "Annotations")}]
    if strays:
        problems.append(f"{where}: component {name!r}: a ParameterBinding holds <{strays[0]}>; SSP 1.0 puts an inline "
                        "parameter set inside <ssd:ParameterValues>")
        return {}
    values = binding.find(f"{_q('ssd', 'ParameterValues')}/{_q('ssv', 'ParameterSet')}")
    if values is None and binding.get("source"):
        ssv = (root_dir / binding.get("source")).resolve()
        if root_dir.resolve() not in ssv.parents or not ssv.is_file():
            problems.append(f"{where}: component {name!r}: parameter file {binding.get('source')!r} is missing")
            return {}
        try:
            values = ET.parse(ssv).getroot()
        except ET.ParseError as error:
            problems.append(f"{where}: {binding.get('source')}: not well-formed XML: {error}")
            return {}
    if values is None:
        return {}
    start = {}
    prefix = binding.get("prefix", "")
    for parameter in values.iterfind(f"{_q('ssv', 'Parameters')}/{_q('ssv', 'Parameter')}"):
        pname = parameter.get("name", "")
        if prefix and pname.startswith(prefix):
            pname = pname[len(prefix):]
        value = _value(parameter, f"{where}: component {name!r}, parameter {pname!r}", problems)
        if value is not None:
            start[pname] = value
    return start


def _connections(system: ET.Element, where: str, problems: list[str]) -> list[dict]:
    """Each connection as a system table's entry, with its linear transformation."""
    connections = []
    for element in system.iterfind(f"{_q('ssd', 'Connections')}/{_q('ssd', 'Connection')}"):
        ends = [element.get(k, "") for k in ("startElement", "startConnector", "endElement", "endConnector")]
        link = {"from": f"{ends[0]}.{ends[1]}", "to": f"{ends[2]}.{ends[3]}"}
        transformation = element.find(_q("ssc", "LinearTransformation"))
        if transformation is not None:
            try:
                link["factor"] = float(transformation.get("factor", "1"))
                link["offset"] = float(transformation.get("offset", "0"))
            except ValueError:
                problems.append(f"{where}: connection {link['from']} -> {link['to']}: invalid linear transformation")
        elif len(element):
            problems.append(f"{where}: connection {link['from']} -> {link['to']}: only linear transformations are supported")
        connections.append(link)
    return connections


def _experiment(root: ET.Element, components: list[dict], where: str, problems: list[str]) -> dict:
    """The system table's experiment from the default experiment and our annotation of it (which
    also gives components their settings, in ``components``)."""
    experiment = {}
    default = root.find(_q("ssd", "DefaultExperiment"))
    if default is None:
        return experiment
    for key, attribute in (("start", "startTime"), ("stop", "stopTime")):
        if default.get(attribute) is not None:
            try:
                experiment[key] = float(default.get(attribute))
            except ValueError:
                problems.append(f"{where}: DefaultExperiment {attribute} = {default.get(attribute)!r} is not a number")
    for annotation in default.iterfind(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}"):
        if annotation.get("type") == ANNOTATION and annotation.find("Experiment") is not None:
            _our_experiment(annotation.find("Experiment"), components, experiment, where, problems)
    return experiment


def _our_experiment(ours: ET.Element, components: list[dict], experiment: dict, where: str, problems: list[str]) -> None:
    """Read our annotation: step, coupling, order and tolerance into ``experiment``, each
    component's isolation, step multiple and tolerance into its entry of ``components``."""
    try:
        experiment["step"] = float(ours.get("step", "1e-3"))
    except ValueError:
        problems.append(f"{where}: annotation step {ours.get('step')!r} is not a number")
    experiment["coupling"] = ours.get("coupling", "gauss-seidel")
    if ours.get("order"):
        experiment["order"] = ours.get("order").split()
    # A component's own settings; one named in no ssd:Component is left to parse_system's checks.
    by_name = {component["name"]: component for component in components}
    for element in ours.iterfind("Component"):
        settings = by_name.get(element.get("name"), {})
        isolate, multiple = element.get("isolate"), element.get("step_multiple")
        if isolate is not None:
            if isolate not in ("true", "false"):
                problems.append(f"{where}: annotation isolate {isolate!r} must be true or false")
            settings["isolate"] = isolate == "true"
        if multiple is not None and not (multiple.isdigit() and int(multiple) >= 1):
            problems.append(f"{where}: annotation step_multiple {multiple!r} must be an integer >= 1")
        elif multiple is not None:
            settings["step_multiple"] = int(multiple)
    tolerances = {"": ours.get("tolerance"), **{c.get("name"): c.get("tolerance") for c in ours.iterfind("Component")}}
    for name, text in tolerances.items():
        if text is None:
            continue
        try:
            value = float(text)
        except ValueError:
            problems.append(f"{where}: annotation tolerance {text!r} is not a number")
            continue
        if not name:
            experiment["tolerance"] = value
        elif name in by_name:
            by_name[name]["tolerance"] = value
