"""Components the master drives: the interface, and FMI 2 co-simulation FMUs through fmpy.

The master talks to a component through :class:`Component` only, so it runs any FMU (Python
or not) and, in tests, mock components. Values move through *readers* and *writers* made once
per set of variables, so the hot loop does no name lookups and builds no ctypes arrays.
"""

from __future__ import annotations

import shutil
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .archive import check_archive, extract_archive
from .errors import ComponentError, SystemDescriptionError

__all__ = ["VariableInfo", "Component", "FmuComponent", "open_fmu_component"]

_LOG_LIMIT = 200

# One extraction per FMU file and process: instances of the same FMU share its (read-only)
# folder, as FMI allows; a sweep or a reproduction then unpacks each FMU once, not once a run.
# The folders are removed when the process ends.
_EXTRACTED: dict[tuple, Path] = {}


def _extracted(path: Path) -> Path:
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    folder = _EXTRACTED.get(key)
    if folder is None or not (folder / "modelDescription.xml").exists():
        folder = extract_archive(path, prefix="hopper-cosim-fmu-")
        if not _EXTRACTED:
            import atexit

            atexit.register(_remove_extracted)
        _EXTRACTED[key] = folder
    return folder


def _remove_extracted() -> None:
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)
    _EXTRACTED.clear()


_FAST_SLAVES: dict[type, type] = {}


def _signatures_cached(slave_class: type) -> type:
    """``slave_class`` (fmpy's FMU2Slave or FMU3Slave) made to bind its C functions from a
    per-class table. fmpy derives each function's argument types with ``inspect.signature`` on
    every instance, about 1 ms an FMU; the table is taken from the first instance and reused.
    Should fmpy's internals differ, the subclass falls back to fmpy's own binding."""
    fast = _FAST_SLAVES.get(slave_class)
    if fast is not None:
        return fast
    signatures: dict[str, tuple] = {}

    def _loadFunctions(self) -> None:
        if signatures:
            try:
                for name, (argnames, argtypes, restype) in signatures.items():
                    function = getattr(self.dll, name)
                    function.argnames, function.argtypes, function.restype = argnames, argtypes, restype
                    self._functions[name] = function
                return
            except AttributeError:  # a library without one of the functions: let fmpy say so
                self._functions.clear()
        slave_class._loadFunctions(self)
        if not signatures:
            signatures.update({name: (getattr(f, "argnames", None), f.argtypes, f.restype)
                               for name, f in self._functions.items()})

    fast = _FAST_SLAVES[slave_class] = type(slave_class.__name__, (slave_class,), {"_loadFunctions": _loadFunctions})
    return fast


def _drop_repeated_path_entries() -> None:
    """pythonfmu puts the FMU's resources folder at the front of ``sys.path`` at every
    instantiation; without this, a sweep's worker would grow it by one entry per FMU and run.
    The first occurrence of each entry is the one imports use, so dropping repeats changes
    nothing else."""
    import sys

    if len(sys.path) != len(set(sys.path)):
        sys.path[:] = list(dict.fromkeys(sys.path))


@dataclass(frozen=True)
class VariableInfo:
    """What the master needs to know of one variable.

    Attributes
    ----------
    name : str
    value_reference : int
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``.
    causality : str
        ``parameter``, ``calculatedParameter``, ``input``, ``output``, ``local``, ``independent``.
    variability : str
    unit : str or None
    start : Any
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    unit: str | None = None
    start: Any = None


class Component(ABC):
    """One simulation unit, with the FMI co-simulation life cycle.

    Attributes
    ----------
    name : str
        Instance name.
    variables : dict of str to VariableInfo
        Every variable, by name.
    """

    name: str
    variables: dict[str, VariableInfo]

    @abstractmethod
    def output_dependencies(self) -> dict[str, set[str] | None]:
        """For each output, the inputs it depends on directly (None: unknown, assume all)."""

    @abstractmethod
    def instantiate(self) -> None: ...

    @abstractmethod
    def setup(self, start_time: float, stop_time: float) -> None:
        """Set up the experiment and enter initialization mode."""

    @abstractmethod
    def exit_initialization(self) -> None: ...

    @abstractmethod
    def reader(self, names: list[str]) -> Callable[[], list]:
        """A function returning the current values of ``names``, in that order."""

    @abstractmethod
    def writer(self, names: list[str]) -> Callable[[list], None]:
        """A function setting ``names`` to the values it is given, in that order."""

    @abstractmethod
    def do_step(self, time: float, step_size: float) -> int:
        """Advance from ``time`` by ``step_size``; returns the FMI status (0 ok, 1 warning)."""

    @abstractmethod
    def terminate(self) -> None: ...

    @abstractmethod
    def free(self) -> None:
        """Release everything; safe to call twice and after any failure."""

    def log_messages(self) -> list[str]:
        """The component's own log, most recent last."""
        return []

    @property
    def can_save_state(self) -> bool:
        """Whether :meth:`save_state` and :meth:`restore_state` work (FMI canGetAndSetFMUstate)."""
        return False

    def save_state(self):
        """A snapshot of the whole state, for :meth:`restore_state`."""
        raise NotImplementedError(f"{self.name} cannot save its state")

    def restore_state(self, state) -> None:
        """Go back to a :meth:`save_state` snapshot."""
        raise NotImplementedError(f"{self.name} cannot restore its state")

    def discard_state(self, state) -> None:
        """Release a snapshot."""

    # -- compiled stepping ------------------------------------------------------------------------
    def native_calls(self, outputs: list[str], inputs: list[str]):
        """The raw FMI entry points reading ``outputs`` and writing ``inputs``, as a
        :class:`cosim.native.gauss_seidel.NativeCalls`, for the master's compiled pass; None
        when the component has none (then the master steps it from Python)."""
        return None

    def stepped_natively(self, time: float) -> None:
        """The compiled pass advanced (or stopped) this component at ``time`` [s]."""
        self._native_time = time

    def call_failed(self, call: str, status: int) -> ComponentError:
        """The error of an FMI ``call`` the compiled pass made, which returned ``status``."""
        return ComponentError(self.name, call, getattr(self, "_native_time", None), f"status {status}", status,
                              self.log_messages())

    def termination_requested(self, status: int) -> ComponentError:
        """The error for a doStep after which the FMU asked to terminate the simulation (FMI 3)."""
        return ComponentError(self.name, "doStep", getattr(self, "_native_time", None),
                              "the FMU asked to terminate the simulation", status, self.log_messages())


# Parsed model descriptions by FMU file (path, size, modification time): a sweep or a
# reproduction opens the same FMUs run after run. Descriptions are only read, never changed.
_DESCRIPTIONS: dict[tuple, Any] = {}


def _read_description(path: Path):
    try:
        stat = path.stat()
    except OSError:
        stat = None
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns) if stat else None
    if key in _DESCRIPTIONS:
        return _DESCRIPTIONS[key]
    description = _parse_description(path)
    if key is not None:
        _DESCRIPTIONS[key] = description
    return description


def _parse_description(path: Path):
    from fmpy import read_model_description

    if not path.is_file():
        raise SystemDescriptionError(f"{path}: no such FMU file")
    names = [entry.filename for entry in check_archive(path)]
    if "modelDescription.xml" not in names:
        raise SystemDescriptionError(f"{path}: not an FMU: the archive has no modelDescription.xml")
    try:
        description = read_model_description(str(path), validate=False)
    except Exception as error:  # fmpy raises assorted errors on malformed descriptions
        raise SystemDescriptionError(f"{path}: cannot read the model description: {error}") from None
    if description.fmiVersion not in ("2.0", "3.0"):
        raise SystemDescriptionError(f"{path}: FMI {description.fmiVersion} is not supported (FMI 2.0 and 3.0 co-simulation)")
    if description.coSimulation is None:
        raise SystemDescriptionError(f"{path}: the FMU has no co-simulation interface (model exchange only)")
    return description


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
        self.description = description if description is not None else _read_description(self.path)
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

    # -- life cycle ----------------------------------------------------------------------------
    def _logger(self, env, instance, status, category, message) -> None:
        text = message.decode(errors="replace") if message else ""
        labels = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
        self._log.append(f"[{labels.get(status, status)}] {text}")
        del self._log[:-_LOG_LIMIT]

    def instantiate(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self._directory = str(_extracted(self.path))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # keep the ctypes callbacks alive as long as the instance
        fmu = self._load(_signatures_cached(FMU2Slave))
        self._call("instantiate", lambda: fmu.instantiate(callbacks=callbacks, loggingOn=True))
        _drop_repeated_path_entries()
        self._fmu = fmu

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
            from .hosting import is_missing_python_symbol, native_host_hint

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
        return ComponentError(self.name, call, self._time, f"status {status}", status, self._log)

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

        from .native.gauss_seidel import NativeCalls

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
        return ComponentError(self.name, "doStep", self._time, "the FMU asked to terminate the simulation", status, self._log)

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


def open_fmu_component(name: str, path: str | Path) -> FmuComponent:
    """A component for the FMU at ``path``, FMI 2.0 or 3.0 (model description read, nothing instantiated)."""
    component = FmuComponent(name, Path(path))
    if component.description.fmiVersion == "3.0":
        from .fmi3_component import Fmu3Component

        return Fmu3Component(name, Path(path), component.description)
    return component
