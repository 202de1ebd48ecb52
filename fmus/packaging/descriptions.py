"""Complete pythonfmu's FMI 2 and pythonfmu3's FMI 3 model descriptions at build time, instead
of switching validation off.

- ``UnitDefinitions`` and a ``unit`` on every Real, read from the unit at the end of the
  variable's description ("Toe force [N]");
- ``ModelStructure``: ``Outputs`` with their real input dependencies (none for the plant, all
  inputs for the ground and the controller) and ``InitialUnknowns`` for every output;
- in FMI 3, display units too (degrees and revolutions per minute for the motor's angle and
  speed), and the same structure by value reference.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

__all__ = ["complete_model_description", "complete_fmi3_model_description"]


def _unit(description: str) -> str | None:
    from fmus.adapters.hopper_fmu_support import unit_of

    return unit_of(description)


def _complete_real(name: str, description: str, typed: ET.Element, starts: dict | None, used: list[str], display: bool) -> None:
    """A Real (FMI 3: Float64) element ``typed`` of variable ``name``: its start with every digit,
    its unit from ``description`` (added to ``used``) and, with ``display``, its display unit."""
    from fmus.packaging.units import BASE_UNITS, DISPLAY_UNITS

    if starts and typed.get("start") is not None and name in starts:
        typed.set("start", repr(float(starts[name])))
    unit = _unit(description)
    if unit is None:
        return
    if unit not in BASE_UNITS:
        raise ValueError(f"variable {name!r}: unit {unit!r} has no definition in fmus/packaging/units.py")
    typed.set("unit", unit)
    if display and unit in DISPLAY_UNITS:
        typed.set("displayUnit", DISPLAY_UNITS[unit][0])
    if unit not in used:
        used.append(unit)


def _unit_definitions(used: list[str], display: bool) -> ET.Element:
    """``UnitDefinitions`` of the units ``used``, with their display units when ``display``."""
    from fmus.packaging.units import BASE_UNITS, DISPLAY_UNITS

    definitions = ET.Element("UnitDefinitions")
    for unit in used:
        element = ET.SubElement(definitions, "Unit", name=unit)
        ET.SubElement(element, "BaseUnit", {key: str(value) for key, value in BASE_UNITS[unit].items()})
        if display and unit in DISPLAY_UNITS:
            shown, factor = DISPLAY_UNITS[unit]
            ET.SubElement(element, "DisplayUnit", name=shown, factor=repr(factor))
    return definitions


def complete_model_description(xml: bytes, direct_feedthrough: bool, starts: dict | None = None) -> bytes:
    """Add unit definitions, units and a complete ModelStructure to a pythonfmu description.

    Parameters
    ----------
    xml : bytes
        ``modelDescription.xml`` as pythonfmu wrote it.
    direct_feedthrough : bool
        Whether the outputs depend on the inputs of the same communication point.
    starts : dict, optional
        The adapter table's start values by name: a Real's start is written with every digit
        (pythonfmu rounds to 16 significant digits, another number than the adapter's default).

    Raises
    ------
    ValueError
        If a Real variable's description names a unit that :mod:`fmus.packaging.units` does not define.
    """
    root = ET.fromstring(xml)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    used: list[str] = []
    for variable in variables:
        real = variable.find("Real")
        if real is not None:
            _complete_real(variable.get("name"), variable.get("description", ""), real, starts, used, display=False)

    # UnitDefinitions come right after CoSimulation in the FMI 2.0 schema.
    definitions = _unit_definitions(used, display=False)
    children = list(root)
    position = next(i for i, child in enumerate(children) if child.tag == "CoSimulation") + 1
    root.insert(position, definitions)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    index = {variable.get("name"): i + 1 for i, variable in enumerate(variables)}
    inputs = [index[v.get("name")] for v in variables if v.get("causality") == "input"]
    outputs = [index[v.get("name")] for v in variables if v.get("causality") == "output"]
    dependencies = " ".join(map(str, inputs)) if direct_feedthrough else ""
    kinds = " ".join("dependent" for _ in inputs) if direct_feedthrough else ""
    outputs_node = ET.SubElement(structure, "Outputs")
    initial_node = ET.SubElement(structure, "InitialUnknowns")
    for output in outputs:
        ET.SubElement(outputs_node, "Unknown", index=str(output), dependencies=dependencies, dependenciesKind=kinds)
        # Without a dependencies attribute an initial unknown may depend on every known.
        ET.SubElement(initial_node, "Unknown", index=str(output))
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def complete_fmi3_model_description(xml: bytes, direct_feedthrough: bool, starts: dict | None = None) -> bytes:
    """:func:`complete_model_description` for pythonfmu3's FMI 3.0 descriptions.

    Float64 variables get their unit (and a display unit where :data:`~fmus.packaging.units.DISPLAY_UNITS`
    has one) and every digit of their start; ``ModelStructure`` lists each output with its
    dependencies on the inputs by value reference (none for the plant) and as an initial unknown.

    Raises
    ------
    ValueError
        If a Float64 variable's description names a unit that :mod:`fmus.packaging.units` does not define.
    """
    root = ET.fromstring(xml)
    variables = list(root.find("ModelVariables"))
    used: list[str] = []
    for variable in variables:
        if variable.tag == "Float64":
            _complete_real(variable.get("name"), variable.get("description", ""), variable, starts, used, display=True)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    definitions = _unit_definitions(used, display=True)
    # UnitDefinitions come right after the interface elements in the FMI 3.0 schema.
    children = list(root)
    position = max(i for i, child in enumerate(children) if child.tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")) + 1
    root.insert(position, definitions)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    inputs = [v.get("valueReference") for v in variables if v.get("causality") == "input"]
    outputs = [v.get("valueReference") for v in variables if v.get("causality") == "output"]
    dependencies = {"dependencies": " ".join(inputs), "dependenciesKind": " ".join("dependent" for _ in inputs)}
    for output in outputs:
        ET.SubElement(structure, "Output", valueReference=output, **(dependencies if direct_feedthrough else {"dependencies": ""}))
    for output in outputs:
        ET.SubElement(structure, "InitialUnknown", valueReference=output)
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
