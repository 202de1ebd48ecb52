"""Mock components the compiled pass can drive: FMI entry points made of ctypes callbacks.

:class:`CallbackComponent` is a :class:`MockComponent` that also answers ``native_calls`` with
C function pointers into its own Python methods, with the FMI 2 or the FMI 3 calling
convention and any of the compiled pass's element types (float32, int8, ...). The Python pass
and the compiled pass then drive the very same behaviour, and the values cross the same
buffer types (the Python side converts through the same ctypes types), so any difference
between their results is the master's.
"""

from __future__ import annotations

import ctypes

from support.mock_components import MockComponent

from cosim.engine.stepping.native.gauss_seidel import ELEMENT_TYPES
from cosim.errors import ComponentError, TerminationRequested
from cosim.fmi.native_calls import NativeCalls

_VR = ctypes.POINTER(ctypes.c_uint)
_DEFAULT_ELEMENTS = {"Real": "float64", "Integer": "int32", "Boolean": "fmi2Boolean"}


def _access(version: int, ctype):
    arguments = [ctypes.c_void_p, _VR, ctypes.c_size_t, ctypes.POINTER(ctype)]
    return ctypes.CFUNCTYPE(ctypes.c_int, *arguments, *([ctypes.c_size_t] if version == 3 else []))


DO_STEP2 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_FLAG = ctypes.POINTER(ctypes.c_bool)
DO_STEP3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                            _FLAG, _FLAG, _FLAG, ctypes.POINTER(ctypes.c_double))


def without_repeated_sets(calls: list[str]) -> list[str]:
    """``calls`` less each set that repeats its group's last values: the calls the compiled
    pass makes where the Python pass makes ``calls`` (it skips those sets, the FMU holding the
    values already)."""
    kept, last = [], {}
    for call in calls:
        if call.startswith("set "):
            element, values = call[4:].split(" ", 1)
            if last.get(element) == values:
                continue
            last[element] = values
        kept.append(call)
    return kept


class CallbackComponent(MockComponent):
    """A mock with raw FMI entry points for the compiled pass.

    Parameters
    ----------
    get_status_at, set_status_at : dict of float to int, optional
        From each time on, get (set) calls return this FMI status, as ``status_at`` does for
        doStep (a status above 1 is a failure in both passes).
    version : int
        2 or 3: the calling convention of the entry points.
    elements : dict of str to str, optional
        The buffer element type of variables (default: float64, int32, fmi2Boolean by type).
    terminate_at : float, optional
        From this time on, doStep asks to terminate the simulation (FMI 3).
    terminate_completed : bool
        It asks after finishing the step (its last successful time is the step's end), as
        Reference-FMUs' Stair does; else it asks instead of stepping.
    **options
        As :class:`MockComponent`.
    """

    def __init__(self, *args, get_status_at=None, set_status_at=None, version=2, elements=None, terminate_at=None,
                 terminate_completed=False, **options):
        super().__init__(*args, **options)
        self.terminate_completed = terminate_completed
        self.get_status_at, self.set_status_at = get_status_at or {}, set_status_at or {}
        self.version, self.elements, self.terminate_at = version, elements or {}, terminate_at
        self.calls: list[str] = []
        self._callbacks = []

    def element(self, name: str) -> str:
        return self.elements.get(name, _DEFAULT_ELEMENTS[self.variables[name].type])

    def _through_buffer(self, name: str, value):
        """``value`` as it comes out of a one-element buffer of the variable's element type."""
        ctype = ELEMENT_TYPES[self.element(name)][1]
        value = ctype(value if ctype in (ctypes.c_double, ctypes.c_float, ctypes.c_bool) else int(value)).value
        return float(value) if self.variables[name].type == "Real" else value

    # -- shared by both passes -----------------------------------------------------------------
    def _status(self, table) -> int:
        status = 0
        for when, value in table.items():
            if self.time >= when - 1e-12:
                status = value
        return status

    def _check(self, table, call: str, time: float) -> None:
        status = self._status(table)
        if status > 1:
            raise ComponentError(self.name, call, time, f"status {status}", status, [f"[error] mock {call} failure"])

    def _groups(self, names) -> dict[str, list[int]]:
        """Positions by element type: one FMI call each, as an FMU component makes them."""
        groups: dict[str, list[int]] = {}
        for position, name in enumerate(names):
            groups.setdefault(self.element(name), []).append(position)
        return groups

    def reader(self, names):
        read, groups = super().reader(names), self._groups(names)

        def checked_read():
            for element in groups:
                self.calls.append(f"get {element}")
                self._check(self.get_status_at, "get", self.time)
            values = read()
            return [self._through_buffer(name, value) for name, value in zip(names, values)]
        return checked_read

    def writer(self, names):
        write, groups = super().writer(names), self._groups(names)

        def checked_write(values):
            converted = [self._through_buffer(name, value) for name, value in zip(names, values)]
            for element, positions in groups.items():
                # With the values, as they cross the buffer: a set that repeats the last one can be told.
                self.calls.append(f"set {element} {[converted[p] for p in positions]!r}")
                self._check(self.set_status_at, "set", self.time)
            write(converted)
        return checked_write

    def do_step(self, time, step_size):
        self.calls.append("doStep")
        status = super().do_step(time, step_size)
        if self.terminate_at is not None and time >= self.terminate_at - 1e-12:
            raise TerminationRequested(self.name, time, status, [], completed=self.terminate_completed)
        return status

    # -- the compiled pass's view ------------------------------------------------------------------
    def native_calls(self, outputs, inputs):
        def entries(names, make):
            made = []
            for element, positions in self._groups(names).items():
                selected = [names[p] for p in positions]
                function = make(element, selected)
                self._callbacks.append(function)
                made.append((element, ctypes.cast(function, ctypes.c_void_p).value,
                             [self.variables[n].value_reference for n in selected], positions))
            return made

        def make_get(element, names):
            read = self.reader(names)
            prototype = _access(self.version, ELEMENT_TYPES[element][1])

            def get(instance, vrs, count, values, *value_count):
                try:
                    got = read()
                except ComponentError as error:
                    return error.status
                for i in range(count):
                    values[i] = got[i]
                return 0
            return prototype(get)

        def make_set(element, names):
            write = self.writer(names)
            prototype = _access(self.version, ELEMENT_TYPES[element][1])

            def set_(instance, vrs, count, values, *value_count):
                try:
                    write([values[i] for i in range(count)])
                except ComponentError as error:
                    return error.status
                return 0
            return prototype(set_)

        def step2(instance, time, step_size, no_prior):
            try:
                return self.do_step(time, step_size)
            except ComponentError as error:
                return error.status

        def step3(instance, time, step_size, no_prior, event, terminate, early, last):
            try:
                return self.do_step(time, step_size)
            except ComponentError as error:
                terminate[0] = isinstance(error, TerminationRequested)
                if terminate[0] and error.completed:
                    last[0] = time + step_size
                return error.status

        do_step = DO_STEP3(step3) if self.version == 3 else DO_STEP2(step2)
        self._callbacks.append(do_step)
        return NativeCalls(self.version, 0, ctypes.cast(do_step, ctypes.c_void_p).value, entries(outputs, make_get),
                           entries(inputs, make_set) if inputs else [])
