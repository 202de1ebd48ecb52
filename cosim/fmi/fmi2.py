"""FMI 2.0 co-simulation FMUs as master components, driven through fmpy's low-level calls."""

from __future__ import annotations

from collections.abc import Callable

from cosim.errors import SystemDescriptionError
from cosim.fmi.caches import drop_repeated_path_entries, extracted, signatures_cached
from cosim.fmi.component import reached
from cosim.fmi.fmu_base import LOG_LIMIT, FmuBase

__all__ = ["Fmu2Component", "FmuComponent", "LOG_LIMIT"]


class Fmu2Component(FmuBase):
    """An FMI 2.0 co-simulation FMU, driven through fmpy's low-level calls (parameters as
    :class:`~cosim.fmi.fmu_base.FmuBase`)."""

    _VERSION, _DO_STEP = 2, "fmi2DoStep"
    # Element types of the compiled pass's buffers, by the master's group of an FMI 2 variable.
    _ELEMENTS = {"Real": "float64", "Integer": "int32", "Boolean": "fmi2Boolean"}

    def _logger(self, env, instance, status, category, message) -> None:
        self._log_message(status, message)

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

    def setup(self, start_time: float, stop_time: float) -> None:
        self.setup_experiment(start_time, stop_time)
        self.enter_initialization()

    def setup_experiment(self, start_time: float, stop_time: float, tolerance: float | None = None) -> None:
        self._time = start_time
        self._call("setupExperiment", lambda: self._fmu.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time))

    def enter_initialization(self) -> None:
        self._call("enterInitializationMode", self._fmu.enterInitializationMode)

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

    def _element(self, group: str, name: str) -> str | None:
        return self._ELEMENTS.get(group)

    def _completed_until(self, end: float) -> bool:
        """``fmi2LastSuccessfulTime`` at ``end`` (to round-off): the FMU finished the step."""
        from ctypes import byref, c_double

        value = c_double(float("nan"))
        try:
            status = self._raw("fmi2GetRealStatus")(self._fmu.component, 2, byref(value))  # 2: fmi2LastSuccessfulTime
        except Exception:  # not exported, or the FMU's own error: it did not say it finished
            return False
        return status == 0 and reached(value.value, end)

    def text_reader(self, names: list[str]) -> Callable[[], list[str]]:
        vrs = [self.variables[name].value_reference for name in names]

        def read() -> list[str]:
            values = self._call("getString", lambda: self._fmu.getString(vrs))
            return [v.decode(errors="replace") if isinstance(v, bytes) else ("" if v is None else str(v)) for v in values]

        return read

    def do_step(self, time: float, step_size: float) -> int:
        self._time = time
        if self._do_step is None:
            self._do_step = self._raw("fmi2DoStep")
        self._step_end = time + step_size
        status = self._do_step(self._fmu.component, time, step_size, 1)
        if status > 1:
            raise self._failed("doStep", status)
        self._time = time + step_size
        return status

    def input_derivative_writer(self, names: list[str]):
        if not self.capability("canInterpolateInputs"):
            return None
        import ctypes

        vrs = (ctypes.c_uint * len(names))(*[self.variables[name].value_reference for name in names])
        orders = (ctypes.c_int * len(names))(*([1] * len(names)))
        buffer = (ctypes.c_double * len(names))()
        function = self._raw("fmi2SetRealInputDerivatives")
        component = self._fmu.component

        def write(values: list) -> None:
            for slot, value in enumerate(values):
                buffer[slot] = value
            status = function(component, vrs, len(names), orders, buffer)
            if status > 1:
                raise self._failed("setRealInputDerivatives", status)

        return write

    def save_state(self):
        return self._call("getFMUstate", self._fmu.getFMUstate)

    def restore_state(self, state) -> None:
        self._call("setFMUstate", lambda: self._fmu.setFMUstate(state))

    def discard_state(self, state) -> None:
        if self._fmu is not None:
            self._call("freeFMUstate", lambda: self._fmu.freeFMUstate(state))


# The name the rest of the project and its users know the FMI 2 component by.
FmuComponent = Fmu2Component
