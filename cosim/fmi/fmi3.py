"""FMI 3.0 co-simulation FMUs for the master, through fmpy's FMU3Slave and raw calls.

The master sees the same :class:`~cosim.fmi.component.Component` interface as for FMI 2; FMI 3
types map onto the master's groups (Float64 and Float32 are Real, the integer types Integer).
Arrays with fixed dimensions are seen element by element, ``vector[1]``, ``matrix[2,1]``
(1-based, row-major as FMI 3 stores them): each element is a variable that can be recorded,
connected and given a start value, while the FMU is always read and set whole arrays at a
time. Event mode, clocks and intermediate updates are not used.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from ctypes import byref, c_bool, c_double
from pathlib import Path

from cosim.errors import SystemDescriptionError
from cosim.fmi.caches import extracted, signatures_cached
from cosim.fmi.component import VariableInfo, reached
from cosim.fmi.fmu_base import FmuBase

__all__ = ["Fmu3Component", "FMI3_TYPES"]

# FMI 3 type -> (the master's group, fmpy ctypes type name, getter, setter)
FMI3_TYPES = {
    "Float64": ("Real", "fmi3Float64", "fmi3GetFloat64", "fmi3SetFloat64"),
    "Float32": ("Real", "fmi3Float32", "fmi3GetFloat32", "fmi3SetFloat32"),
    "Int32": ("Integer", "fmi3Int32", "fmi3GetInt32", "fmi3SetInt32"),
    "Int16": ("Integer", "fmi3Int16", "fmi3GetInt16", "fmi3SetInt16"),
    "Int8": ("Integer", "fmi3Int8", "fmi3GetInt8", "fmi3SetInt8"),
    "UInt32": ("Integer", "fmi3UInt32", "fmi3GetUInt32", "fmi3SetUInt32"),
    "UInt16": ("Integer", "fmi3UInt16", "fmi3GetUInt16", "fmi3SetUInt16"),
    "UInt8": ("Integer", "fmi3UInt8", "fmi3GetUInt8", "fmi3SetUInt8"),
    "Int64": ("Integer", "fmi3Int64", "fmi3GetInt64", "fmi3SetInt64"),
    "UInt64": ("Integer", "fmi3UInt64", "fmi3GetUInt64", "fmi3SetUInt64"),
    "Enumeration": ("Integer", "fmi3Int64", "fmi3GetInt64", "fmi3SetInt64"),
    "Boolean": ("Boolean", "fmi3Boolean", "fmi3GetBoolean", "fmi3SetBoolean"),
}


def _array_start(start, size: int) -> list:
    """An array's start attribute (values separated by blanks) as one value per element
    (None for every element when there is none; one value repeated when one is given)."""
    if start is None:
        return [None] * size
    parts = str(start).split()
    if len(parts) == 1:
        parts *= size
    if len(parts) != size:
        raise SystemDescriptionError(f"an array start value {start!r} has {len(parts)} values for {size} elements")
    return parts


def _typed(text, group: str):
    """An element's start text as the value its buffer takes (0 when there is none)."""
    if text is None:
        return 0
    if group == "Boolean":
        return str(text).lower() in ("true", "1")
    return float(text) if group == "Real" else int(text)


class Fmu3Component(FmuBase):
    """An FMI 3.0 co-simulation FMU."""

    def __init__(self, name: str, path: Path, description=None) -> None:
        super().__init__(name, path, description)
        # Report FMI 3 types in the master's terms, so connections check across FMI versions.
        self.fmi3_types = {v.name: v.type for v in self.description.modelVariables}
        # Arrays by name: (shape, element names in storage order); structural parameters that
        # fix a dimension, which may not be changed (the array would change shape).
        self.arrays: dict[str, tuple[tuple[int, ...], list[str]]] = {}
        self.structural = frozenset(d.variable.name for v in self.description.modelVariables for d in v.dimensions
                                    if d.variable is not None)
        variables = {}
        for v in self.description.modelVariables:
            group = FMI3_TYPES.get(v.type, (v.type,))[0]
            if not v.shape:
                variables[v.name] = VariableInfo(v.name, v.valueReference, group, v.causality, v.variability, v.unit, v.start)
                continue
            elements = [f"{v.name}[{','.join(map(str, index))}]"
                        for index in itertools.product(*(range(1, n + 1) for n in v.shape))]
            starts = _array_start(v.start, len(elements))
            self.arrays[v.name] = (tuple(v.shape), elements)
            for element, start in zip(elements, starts):
                variables[element] = VariableInfo(element, v.valueReference, group, v.causality, v.variability, v.unit, start)
                self.fmi3_types[element] = v.type
        self.variables = variables
        self._element_of = {element: (array, position) for array, (_, elements) in self.arrays.items()
                            for position, element in enumerate(elements)}
        self._step_flags = (c_bool(), c_bool(), c_bool(), c_double())

    def instantiate(self) -> None:
        from fmpy.fmi3 import FMU3Slave

        self._claim_process()
        self._directory = str(extracted(self.path))
        fmu = self._load(signatures_cached(FMU3Slave))

        def log_message(environment, status, category, message):
            self._log_message(status, message)

        self._call("instantiate", lambda: fmu.instantiate(loggingOn=True, logMessage=log_message))
        self._fmu = fmu

    def setup(self, start_time: float, stop_time: float) -> None:
        self.setup_experiment(start_time, stop_time)
        self.enter_initialization()

    def enter_initialization(self) -> None:
        # FMI 3 has no setupExperiment: times and tolerance go with initialization mode.
        start_time, stop_time, tolerance = self._experiment
        self._time = start_time
        self._call("enterInitializationMode",
                   lambda: self._fmu.enterInitializationMode(tolerance=tolerance, startTime=start_time, stopTime=stop_time))

    _passes_value_count = True

    # The compiled pass's buffer types by FMI 3 type. 64-bit integers (and enumerations, which
    # are Int64) are left to the Python pass: the compiled pass carries values as doubles,
    # exact for integers up to 2^53 only.
    _FMI3_ELEMENTS = {"Float64": "float64", "Float32": "float32", "Int8": "int8", "Int16": "int16",
                      "Int32": "int32", "UInt8": "uint8", "UInt16": "uint16", "UInt32": "uint32", "Boolean": "bool"}
    _VERSION, _DO_STEP = 3, "fmi3DoStep"

    def reader(self, names: list[str]):
        if not any(name in self._element_of for name in names):
            return super().reader(names)
        return self._array_access(names, reading=True)

    def writer(self, names: list[str]):
        if not any(name in self._element_of for name in names):
            return super().writer(names)
        return self._array_access(names, reading=False)

    def _array_access(self, names: list[str], reading: bool):
        """A reader or writer of ``names`` where some are array elements: per FMI type one call
        for the whole arrays involved (and the scalars). A writer sets every element of an
        array, the ones not among ``names`` at the values last set (at first their start)."""
        import fmpy.fmi3 as fmi3

        calls = []
        for kind, entries in self._array_plan(names).items():
            group, ctype, getter, setter = FMI3_TYPES[kind]
            vrs = (fmi3.fmi3ValueReference * len(entries))(*(self._value_reference(array) for array, _, _ in entries))
            total = sum(size for _, size, _ in entries)
            buffer = (getattr(fmi3, ctype) * total)()
            offset, slots = 0, []
            for array, size, positions in entries:
                for element in range(size):
                    if array in self.arrays:
                        buffer[offset + element] = _typed(self.variables[self.arrays[array][1][element]].start, group)
                slots += [(offset + element, position) for element, position in positions.items()]
                offset += size
            calls.append((self._raw(getter if reading else setter), vrs, len(entries), buffer, total, slots, group == "Boolean"))
        component = self._fmu.component

        def read() -> list:
            values = [None] * len(names)
            for function, vrs, count, buffer, total, slots, boolean in calls:
                status = function(component, vrs, count, buffer, total)
                if status > 1:
                    raise self._failed("get", status)
                for slot, position in slots:
                    values[position] = (buffer[slot] != 0) if boolean else buffer[slot]
            return values

        def write(values: list) -> None:
            for function, vrs, count, buffer, total, slots, _ in calls:
                for slot, position in slots:
                    buffer[slot] = values[position]
                status = function(component, vrs, count, buffer, total)
                if status > 1:
                    raise self._failed("set", status)

        return read if reading else write

    def _array_plan(self, names: list[str]) -> dict[str, list]:
        """Per FMI type, the arrays (and scalars) ``names`` touch: (name, size, {element position:
        position in ``names``}), in the order first met."""
        plan: dict[str, list] = {}
        for position, name in enumerate(names):
            kind = self.fmi3_types[name]
            if kind not in FMI3_TYPES:
                raise SystemDescriptionError(f"{self.name}.{name}: FMI 3 {kind} variables cannot be exchanged")
            array, element = self._element_of.get(name, (name, 0))
            entries = plan.setdefault(kind, [])
            entry = next((e for e in entries if e[0] == array), None)
            if entry is None:
                size = len(self.arrays[array][1]) if array in self.arrays else 1
                entry = (array, size, {})
                entries.append(entry)
            entry[2][element] = position
        return plan

    def _value_reference(self, name: str) -> int:
        if name in self.arrays:
            return self.variables[self.arrays[name][1][0]].value_reference
        return self.variables[name].value_reference

    def _element(self, group: str, name: str) -> str | None:
        # Arrays go through the Python pass (the compiled pass moves one value per reference).
        return None if name in self._element_of else self._FMI3_ELEMENTS.get(self.fmi3_types[name])

    def _groups(self, names: list[str]):
        import fmpy.fmi3 as fmi3

        groups: dict[str, list[int]] = {}
        for position, name in enumerate(names):
            kind = self.fmi3_types[name]
            if kind not in FMI3_TYPES:
                raise SystemDescriptionError(f"{self.name}.{name}: FMI 3 {kind} variables cannot be exchanged")
            groups.setdefault(kind, []).append(position)
        prepared = []
        for kind, positions in groups.items():
            group, ctype, getter, setter = FMI3_TYPES[kind]
            vrs = (fmi3.fmi3ValueReference * len(positions))(*(self.variables[names[p]].value_reference for p in positions))
            prepared.append((group, positions, vrs, (getattr(fmi3, ctype) * len(positions))(), getter, setter))
        return prepared

    def set_binary(self, name: str, value: bytes) -> None:
        """Set a Binary parameter or input (start values only; Binary is never connected)."""
        vr = self.variables[name].value_reference
        self._call("setBinary", lambda: self._fmu.setBinary([vr], [value]))

    def text_reader(self, names: list[str]) -> Callable[[], list[str]]:
        strings = [(i, self.variables[n].value_reference) for i, n in enumerate(names) if self.fmi3_types[n] == "String"]
        binaries = [(i, self.variables[n].value_reference) for i, n in enumerate(names) if self.fmi3_types[n] == "Binary"]

        def read() -> list[str]:
            values = [""] * len(names)
            if strings:
                for (i, _), value in zip(strings, self._call("getString", lambda: self._fmu.getString([vr for _, vr in strings]))):
                    values[i] = value
            if binaries:
                for (i, _), value in zip(binaries, self._call("getBinary", lambda: self._fmu.getBinary([vr for _, vr in binaries]))):
                    values[i] = "" if value is None else value.hex()
            return values

        return read

    def do_step(self, time: float, step_size: float) -> int:
        self._time = time
        if self._do_step is None:
            self._do_step = self._raw("fmi3DoStep")
        event, terminate, early, last = self._step_flags
        last.value = time  # the step's start unless the FMU says it got further
        status = self._do_step(self._fmu.component, time, step_size, True, byref(event), byref(terminate),
                               byref(early), byref(last))
        if status > 1:
            raise self._failed("doStep", status)
        if terminate.value:
            end = time + step_size
            completed = reached(last.value, end)  # it finished the step, then asked
            if completed:
                self._time = end
            raise self.termination_requested(status, completed)
        self._time = time + step_size
        return status

    def save_state(self):
        return self._call("getFMUState", self._fmu.getFMUState)

    def restore_state(self, state) -> None:
        self._call("setFMUState", lambda: self._fmu.setFMUState(state))

    def discard_state(self, state) -> None:
        if self._fmu is not None:
            self._call("freeFMUState", lambda: self._fmu.freeFMUState(state))
