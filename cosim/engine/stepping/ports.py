"""What one component needs per step: which published values feed which of its inputs.

Made once at initialization (:func:`wire`), after which the passes only index lists: no name
lookups in the hot loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from cosim.fmi import Component
from cosim.system.spec import SystemSpec

__all__ = ["Port", "wire", "input_values", "TEXT_TYPES"]

# Outputs are grouped by type (Real, Integer, Boolean), declaration order within: a read is
# then one slice copy per FMI call.
_RANK = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}
# Outputs that are recorded as text, never exchanged: String, and FMI 3 Binary (as hex).
TEXT_TYPES = {"String", "Binary"}
# Outputs that are neither exchanged nor recorded (FMI 3 clocks tick in event mode, not used).
_UNRECORDED = {"Clock"}


@dataclass
class Port:
    """One component as the passes see it.

    Attributes
    ----------
    component : Component
    multiple : int
        Steps every ``multiple`` base steps.
    outputs : list of str
        Recorded and published outputs, in column order.
    inputs : list of str
        Connected inputs, in ``sources`` order.
    sources : list of tuple
        Per input: source instance, index in its outputs, factor, offset, whether scaled.
    steps_at_end : bool
        Whether an output depends directly on a connected input (stepped at its step's end).
    real_positions : list of int
        Positions of the Real outputs, for the finite check.
    read, write : callable
        The component's reader of ``outputs`` and writer of ``inputs`` (None without inputs).
    texts : list of str
        String and Binary outputs: recorded at every communication point, never connected.
    read_texts : callable or None
        Their reader (None without such outputs).
    last_end : int
        Base step at which its last step ended.
    """

    component: Component
    multiple: int
    outputs: list[str]
    inputs: list[str] = field(default_factory=list)
    sources: list[tuple[str, int, float, float, bool]] = field(default_factory=list)
    steps_at_end: bool = False
    real_positions: list[int] = field(default_factory=list)
    read: Callable[[], list] | None = None
    write: Callable[[list], None] | None = None
    last_end: int = 0
    texts: list[str] = field(default_factory=list)
    read_texts: Callable[[], list[str]] | None = None


def wire(system: SystemSpec, components: dict[str, Component]) -> dict[str, Port]:
    """A :class:`Port` per component, in declaration order (readers and writers made here, so
    the components must be instantiated)."""
    by_target: dict[str, list] = {}
    for connection in system.connections:
        by_target.setdefault(connection.target_instance, []).append(connection)
    outputs = {
        name: sorted((v.name for v in c.variables.values()
                      if v.causality == "output" and v.type not in TEXT_TYPES | _UNRECORDED),
                     key=lambda n, c=c: _RANK.get(c.variables[n].type, 4))
        for name, c in components.items()
    }
    ports = {}
    for spec in system.components:
        component = components[spec.name]
        port = Port(component, spec.step_multiple, outputs[spec.name])
        dependencies = component.output_dependencies()
        for connection in by_target.get(spec.name, []):
            port.inputs.append(connection.target_variable)
            index = outputs[connection.source_instance].index(connection.source_variable)
            scaled = connection.factor != 1.0 or connection.offset != 0.0
            port.sources.append((connection.source_instance, index, connection.factor, connection.offset, scaled))
            if any(deps is None or connection.target_variable in deps for deps in dependencies.values()):
                port.steps_at_end = True
        port.real_positions = [i for i, name in enumerate(port.outputs) if component.variables[name].type == "Real"]
        port.read = component.reader(port.outputs)
        port.write = component.writer(port.inputs) if port.inputs else None
        port.texts = [v.name for v in component.variables.values() if v.causality == "output" and v.type in TEXT_TYPES]
        port.read_texts = component.text_reader(port.texts) if port.texts else None
        ports[spec.name] = port
    return ports


def input_values(port: Port, published: dict[str, list]) -> list:
    """The values ``port``'s inputs take from ``published`` (target = factor * source + offset)."""
    return [
        published[instance][index] * factor + offset if scaled else published[instance][index]
        for instance, index, factor, offset, scaled in port.sources
    ]
