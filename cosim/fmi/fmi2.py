"""FMI 2.0 co-simulation FMUs as master components, driven through fmpy's low-level calls."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from cosim.errors import ComponentError, SystemDescriptionError, TerminationRequested
from cosim.fmi.caches import drop_repeated_path_entries, extracted, read_description, signatures_cached
from cosim.fmi.component import Component, VariableInfo

__all__ = ["FmuComponent", "LOG_LIMIT"]

# Log messages kept per instance (the most recent).
LOG_LIMIT = 200

# The live instance of each FMU that can be instantiated only once per process, by GUID.
_ALIVE_ONCE: dict[str, str] = {}


class FmuComponent(Component):
    """An FMI 2.0 co-simulation FMU, driven through fmpy's low-level calls.

    Parameters
    ----------
    name : str
        Instance name.
    path : Path
        The FMU file.
    """

    def __init__(self, name: str, path: Path, description=None) -> None:
        self.name = name
        self.path = Path(path)
        self.description = description if description is not None else read_description(self.path)
        self.variables = {
            v.name: VariableInfo(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.start)
            for v in self.description.modelVariables
        }
        self._fmu = None
        self._do_step = None
        self._fatal = False
        self._directory: str | None = None
        self._log: list[str] = []
        self._callbacks = None
        self._time = self.description.defaultExperiment.startTime if self.description.defaultExperiment else 0.0

    # -- structure -----------------------------------------------------------------------------
    def output_dependencies(self) -> dict[str, set[str] | None]:
        result: dict[str, set[str] | None] = {}
        for unknown in self.description.outputs:
            deps = unknown.dependencies
            result[unknown.variable.name] = None if deps is None else {d.name for d in deps if d.causality == "input"}
        for v in self.description.modelVariables:
            if v.causality == "output" and v.name not in result:
                result[v.name] = None
        return result

    @property
    def _made_by_pythonfmu(self) -> bool:
        return (self.description.generationTool or "").startswith("PythonFMU")

    def capability(self, flag: str):
        if flag == "identity":
            return self.description.guid
        if flag == "needsExecutionTool" and self._made_by_pythonfmu:
            # pythonfmu declares it because its FMUs need a Python interpreter, which this
            # process is: the one execution tool we provide.
            return False
        value = getattr(self.description.coSimulation, flag, None)
        return None if value is None else bool(value) if not isinstance(value, str) else value.lower() == "true"

    # -- life cycle ----------------------------------------------------------------------------
    def _logger(self, env, instance, status, category, message) -> None:
        text = message.decode(errors="replace") if message else ""
        labels = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
        self._log.append(f"[{labels.get(status, status)}] {text}")
        del self._log[:-LOG_LIMIT]

    def instantiate(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self._claim_process()
        self._directory = str(extracted(self.path))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # keep the ctypes callbacks alive as long as the instance
        fmu = self._load(signatures_cached(FMU2Slave))
        self._call("instantiate", lambda: fmu.instantiate(callbacks=callbacks, loggingOn=True))
        drop_repeated_path_entries()
        self._fmu = fmu

    def _claim_process(self) -> None:
        """Refuse a second live instance of an FMU declared ``canBeInstantiatedOnlyOncePerProcess``
        (it keeps its state in globals: a second instance would corrupt the first)."""
        if not self.capability("canBeInstantiatedOnlyOncePerProcess"):
            return
        guid = self.description.guid
        if guid in _ALIVE_ONCE:
            raise ComponentError(self.name, "instantiate", self._time,
                                 f"the FMU can be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess "
                                 f"= true) and instance {_ALIVE_ONCE[guid]!r} of it is alive; run the other in another "
                                 f"process (a sweep's worker processes run one at a time each)")
        _ALIVE_ONCE[guid] = self.name
        self._claimed = guid

    def _release_process(self) -> None:
        guid = getattr(self, "_claimed", None)
        if guid is not None and _ALIVE_ONCE.get(guid) == self.name:
            del _ALIVE_ONCE[guid]
        self._claimed = None

    def _load(self, slave_class):
        """An fmpy slave of ``slave_class`` for this FMU, its library loaded.

        Raises
        ------
        ComponentError
            When the binary is missing for this platform or does not load into this process.
        """
        try:
            return slave_class(guid=self.description.guid, unzipDirectory=self._directory,
                               modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=self.name)
        except Exception as error:  # fmpy raises a bare Exception for a missing or unloadable library
            from cosim.fmi.hosting import is_missing_python_symbol, native_host_hint

            hint = f"; {native_host_hint()}" if is_missing_python_symbol(str(error)) else ""
            raise ComponentError(self.name, "load binary", self._time, f"{error}{hint}") from None

    def _call(self, call: str, function: Callable[[], Any]) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            return function()
        except FMICallException as error:
            if error.status == 4:
                # fmi2Fatal: the standard allows no further call on any instance of the FMU.
                self._fatal = True
            raise ComponentError(self.name, call, self._time, f"status {error.status}", error.status, self._log) from None
        except ComponentError:
            raise
        except Exception as error:
            raise ComponentError(self.name, call, self._time, str(error), None, self._log) from None

    def setup(self, start_time: float, stop_time: float) -> None:
        self._time = start_time
        self._call("setupExperiment", lambda: self._fmu.setupExperiment(startTime=start_time, stopTime=stop_time))
        self._call("enterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization(self) -> None:
        self._call("exitInitializationMode", self._fmu.exitInitializationMode)

    # -- values ----------------------------------------------------------------------------------
    # FMI 3 value functions take the number of values after the buffer; FMI 2 ones do not.
    _passes_value_count = False

    def _groups(self, names: list[str]):
        """Per type: positions in ``names``, value references, a value buffer, get and set functions."""
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        kinds = {"Real": (fmi2Real, "fmi2GetReal", "fmi2SetReal"), "Integer": (fmi2Integer, "fmi2GetInteger", "fmi2SetInteger"),
                 "Boolean": (fmi2Boolean, "fmi2GetBoolean", "fmi2SetBoolean")}
        groups: dict[str, list[int]] = {}
        for position, name in enumerate(names):
            info = self.variables[name]
            key = "Integer" if info.type == "Enumeration" else info.type
            if key not in kinds:
                raise SystemDescriptionError(f"{self.name}.{name}: {info.type} variables cannot be exchanged")
            groups.setdefault(key, []).append(position)
        prepared = []
        for kind, positions in groups.items():
            ctype, getter, setter = kinds[kind]
            vrs = (fmi2ValueReference * len(positions))(*(self.variables[names[p]].value_reference for p in positions))
            prepared.append((kind, positions, vrs, (ctype * len(positions))(), getter, setter))
        return prepared

    def _raw(self, name: str):
        """The FMU's own C function, without fmpy's per-call Python wrapper (about 1 us a call
        on this machine, a third of a pythonfmu call); the status is checked here instead."""
        return self._fmu._functions[name]

    def _failed(self, call: str, status: int) -> ComponentError:
        if status == 4:
            self._fatal = True
        if call == "doStep" and status == 2 and self._asks_to_terminate():
            return self.termination_requested(status)
        return ComponentError(self.name, call, self._time, f"status {status}", status, self._log)

    def _asks_to_terminate(self) -> bool:
        """After a Discard: does the FMU report ``fmi2Terminated`` (it wants the simulation to
        end, FMI 2.0 section 4.2.3)? An FMU that cannot answer does not.

        pythonfmu 0.7 reports ``fmi2Terminated`` true after every Discard (a ``do_step`` that
        returns False; measured), so it cannot tell a refused step from a request to end: for
        FMUs it generated, a Discard stays a Discard.
        """
        from ctypes import byref

        if self._made_by_pythonfmu:
            return False
        from fmpy.fmi2 import fmi2Boolean, fmi2Terminated

        value = fmi2Boolean(0)
        try:
            status = self._raw("fmi2GetBooleanStatus")(self._fmu.component, fmi2Terminated, byref(value))
        except Exception:  # not exported, or the FMU's own error
            return False
        return status == 0 and bool(value.value)

    def reader(self, names: list[str]) -> Callable[[], list]:
        groups = self._groups(names)
        size = len(names)
        with_count = self._passes_value_count
        calls = [(self._raw(getter), positions, vrs, buffer, kind == "Boolean", len(positions))
                 for kind, positions, vrs, buffer, getter, _ in groups]
        component = self._fmu.component
        contiguous = [c[1] for c in calls] == [list(range(sum(len(c[1]) for c in calls[:i]),
                                                          sum(len(c[1]) for c in calls[:i + 1]))) for i in range(len(calls))]

        def call(function, vrs, count, buffer):
            status = function(component, vrs, count, buffer, count) if with_count else function(component, vrs, count, buffer)
            if status > 1:
                raise self._failed("get", status)

        if contiguous:
            # Names grouped by type (the master orders them so): one slice copy per group.
            def read_grouped() -> list:
                values = []
                for function, _, vrs, buffer, boolean, count in calls:
                    call(function, vrs, count, buffer)
                    values += [v != 0 for v in buffer] if boolean else buffer[:]
                return values

            return read_grouped

        def read() -> list:
            values = [None] * size
            for function, positions, vrs, buffer, boolean, count in calls:
                call(function, vrs, count, buffer)
                for position, value in zip(positions, buffer):
                    values[position] = (value != 0) if boolean else value
            return values

        return read

    def writer(self, names: list[str]) -> Callable[[list], None]:
        with_count = self._passes_value_count
        calls = [(self._raw(setter), positions, vrs, buffer, len(positions))
                 for _, positions, vrs, buffer, _, setter in self._groups(names)]
        component = self._fmu.component

        def write(values: list) -> None:
            for function, positions, vrs, buffer, count in calls:
                for slot, position in enumerate(positions):
                    buffer[slot] = values[position]
                status = (function(component, vrs, count, buffer, count) if with_count
                          else function(component, vrs, count, buffer))
                if status > 1:
                    raise self._failed("set", status)

        return write

    # Element types of the compiled pass's buffers, by the master's group of an FMI 2 variable.
    _ELEMENTS = {"Real": "float64", "Integer": "int32", "Boolean": "fmi2Boolean"}
    _VERSION, _DO_STEP = 2, "fmi2DoStep"

    def _element(self, group: str, name: str) -> str | None:
        return self._ELEMENTS.get(group)

    def native_calls(self, outputs: list[str], inputs: list[str]):
        import ctypes

        from cosim.fmi.native_calls import NativeCalls

        def address(function: str) -> int:
            return ctypes.cast(self._raw(function), ctypes.c_void_p).value

        def entries(names: list[str], which: int):
            prepared = []
            for group, positions, vrs, _, *functions in self._groups(names):
                element = self._element(group, names[positions[0]])
                if element is None:
                    return None
                prepared.append((element, address(functions[which]), list(vrs), list(positions)))
            return prepared

        get, set_ = entries(outputs, 0), entries(inputs, 1) if inputs else []
        if get is None or set_ is None:
            return None
        instance = self._fmu.component
        instance = instance.value if hasattr(instance, "value") else instance
        return NativeCalls(self._VERSION, instance, address(self._DO_STEP), get, set_)

    def stepped_natively(self, time: float) -> None:
        self._time = time

    def call_failed(self, call: str, status: int) -> ComponentError:
        return self._failed(call, status)

    def termination_requested(self, status: int) -> ComponentError:
        return TerminationRequested(self.name, self._time, status, self._log)

    def text_reader(self, names: list[str]) -> Callable[[], list[str]]:
        vrs = [self.variables[name].value_reference for name in names]

        def read() -> list[str]:
            values = self._call("getString", lambda: self._fmu.getString(vrs))
            return [v.decode(errors="replace") if isinstance(v, bytes) else ("" if v is None else str(v)) for v in values]

        return read

    def set_string(self, name: str, value: str) -> None:
        """Set a String parameter or input (start values only; strings are never connected)."""
        info = self.variables[name]
        self._call("setString", lambda: self._fmu.setString([info.value_reference], [value]))

    def do_step(self, time: float, step_size: float) -> int:
        self._time = time
        if self._do_step is None:
            self._do_step = self._raw("fmi2DoStep")
        status = self._do_step(self._fmu.component, time, step_size, 1)
        if status > 1:
            raise self._failed("doStep", status)
        self._time = time + step_size
        return status

    def terminate(self) -> None:
        if self._fmu is not None and not self._fatal:
            self._call("terminate", self._fmu.terminate)

    def free(self) -> None:
        fmu, self._fmu = self._fmu, None
        self._release_process()
        try:
            if fmu is not None and not self._fatal:
                try:
                    fmu.freeInstance()
                except Exception:
                    pass  # a failing fmi2FreeInstance must not stop the cleanup
            # After fmi2Fatal nothing may be called, not even fmi2FreeInstance, and unloading
            # the library under a corrupted instance crashes the interpreter later: the
            # instance and its library stay mapped until the process ends.
        finally:
            self._directory = None  # the shared extraction stays for other instances

    def log_messages(self) -> list[str]:
        return list(self._log)

    @property
    def can_save_state(self) -> bool:
        return bool(self.description.coSimulation.canGetAndSetFMUstate)

    def save_state(self):
        return self._call("getFMUstate", self._fmu.getFMUstate)

    def restore_state(self, state) -> None:
        self._call("setFMUstate", lambda: self._fmu.setFMUstate(state))

    def discard_state(self, state) -> None:
        if self._fmu is not None:
            self._call("freeFMUstate", lambda: self._fmu.freeFMUstate(state))
