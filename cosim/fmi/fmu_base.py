"""What FMI 2.0 and FMI 3.0 co-simulation FMUs share as master components: the model
description's variables and structure, the life cycle's bookkeeping (once-per-process
instances, fatal errors, the log), value readers and writers over raw calls, the compiled
pass's entry points, termination and freeing.

:class:`~cosim.fmi.fmi2.Fmu2Component` and :class:`~cosim.fmi.fmi3.Fmu3Component` add what
differs: instantiation and callbacks, the experiment's setup, the value types, doStep and the
FMU state calls.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosim import interruption
from cosim.errors import ComponentError, TerminationRequested
from cosim.fmi.binding import bind
from cosim.fmi.caches import read_description
from cosim.fmi.component import Component, VariableInfo

__all__ = ["FmuBase", "LOG_LIMIT"]

# Log messages kept per instance (the most recent).
LOG_LIMIT = 200

# The live instance of each FMU that can be instantiated only once per process, by GUID.
_ALIVE_ONCE: dict[str, str] = {}

_STATUS_LABELS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


class FmuBase(Component):
    """An FMI co-simulation FMU as a master component: what FMI 2.0 and 3.0 share.

    Parameters
    ----------
    name : str
        Instance name.
    path : Path
        The FMU file.
    description : fmpy ModelDescription, optional
        Its parsed model description (read from ``path`` when not given).
    """

    # Subclasses: the compiled pass's FMI version and doStep name; whether value functions
    # take the number of values after the buffer (FMI 3) or not (FMI 2).
    _VERSION: int
    _DO_STEP: str
    _passes_value_count = False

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
        self._bound: dict[str, Any] = {}
        self._step_end: float | None = None  # where the doStep under way was to end [s]
        # Until setupExperiment the FMU's own start time, if it names one (fmpy reads it as text).
        experiment = self.description.defaultExperiment
        self._time = float(experiment.startTime) if experiment is not None and experiment.startTime is not None else 0.0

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
    def _log_message(self, status: int, message: bytes | None) -> None:
        """Keep one message of the FMU's logger, labelled with its status."""
        text = message.decode(errors="replace") if message else ""
        self._log.append(f"[{_STATUS_LABELS.get(status, status)}] {text}")
        del self._log[:-LOG_LIMIT]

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

    def exit_initialization(self) -> None:
        self._call("exitInitializationMode", self._fmu.exitInitializationMode)

    # -- values ----------------------------------------------------------------------------------
    def _raw(self, name: str):
        """The FMU's own C function ``name``, bound by :mod:`cosim.fmi.binding` with the
        standard's signature, without fmpy's per-call Python wrapper; the status is checked
        by the caller. Bound once per instance."""
        function = self._bound.get(name)
        if function is None:
            function = self._bound[name] = bind(self._fmu.dll, name)
        return function

    def _failed(self, call: str, status: int, step_end: float | None = None) -> ComponentError:
        if status == 4:
            self._fatal = True
        if call == "doStep" and status == 2 and self._asks_to_terminate():
            end = step_end if step_end is not None else self._step_end
            completed = end is not None and self._completed_until(end)
            if completed:
                self._time = end
            return self.termination_requested(status, completed)
        return ComponentError(self.name, call, self._time, f"status {status}", status, self._log)

    def _asks_to_terminate(self) -> bool:
        """After a Discard of doStep: does the FMU want the simulation to end? (FMI 3 says so in
        doStep's own flag; see the FMI 2 subclass.)"""
        return False

    def _completed_until(self, end: float) -> bool:
        """Whether the FMU, asking to end the simulation, had finished its step to ``end`` [s]
        (see the FMI 2 subclass; FMI 3 says so in doStep's last successful time)."""
        return False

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

    def _element(self, group: str, name: str) -> str | None:
        """The compiled pass's buffer type for ``name`` of the master's ``group``; None keeps
        the Python pass."""
        return None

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

    def call_failed(self, call: str, status: int, step_end: float | None = None) -> ComponentError:
        return self._failed(call, status, step_end)

    def termination_requested(self, status: int, completed: bool = False) -> ComponentError:
        return TerminationRequested(self.name, self._time, status, self._log, completed)

    def set_string(self, name: str, value: str) -> None:
        """Set a String parameter or input (start values only; strings are never connected)."""
        info = self.variables[name]
        self._call("setString", lambda: self._fmu.setString([info.value_reference], [value]))

    def terminate(self) -> None:
        if self._fmu is not None and not self._fatal:
            self._call("terminate", self._fmu.terminate)

    def free(self) -> None:
        fmu, self._fmu = self._fmu, None
        self._release_process()
        try:
            if fmu is not None and not self._fatal:
                try:
                    with interruption.deferred(raising=False):  # pythonfmu's C++ frees Python objects here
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

    def default_tolerance(self) -> float | None:
        experiment = self.description.defaultExperiment
        return None if experiment is None or experiment.tolerance is None else float(experiment.tolerance)

    @property
    def can_save_state(self) -> bool:
        return bool(self.description.coSimulation.canGetAndSetFMUstate)

