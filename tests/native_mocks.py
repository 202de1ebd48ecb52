"""Mock components the compiled pass can drive: FMI 2 entry points made of ctypes callbacks.

:class:`CallbackComponent` is a :class:`MockComponent` that also answers ``fmi2_calls`` with
C function pointers into its own Python methods. The Python pass and the compiled pass then
drive the very same behaviour, so any difference between their results is the master's.
"""

from __future__ import annotations

import ctypes

from mock_components import MockComponent

from cosim.errors import ComponentError
from cosim.native.gauss_seidel import Fmi2Calls

_VR = ctypes.POINTER(ctypes.c_uint)
GET_REAL = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _VR, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
GET_INT = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _VR, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int))
DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_TYPES = {"Real": (GET_REAL, GET_REAL), "Integer": (GET_INT, GET_INT), "Boolean": (GET_INT, GET_INT)}


class CallbackComponent(MockComponent):
    """A mock with FMI 2 entry points for the compiled pass.

    Parameters
    ----------
    get_status_at, set_status_at : dict of float to int, optional
        From each time on, get (set) calls return this FMI status, as ``status_at`` does for
        doStep (a status above 1 is a failure in both passes).
    **options
        As :class:`MockComponent`.
    """

    def __init__(self, *args, get_status_at=None, set_status_at=None, **options):
        super().__init__(*args, **options)
        self.get_status_at, self.set_status_at = get_status_at or {}, set_status_at or {}
        self.calls: list[str] = []
        self._callbacks = []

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

    def _kinds(self, names) -> list[str]:
        return list(dict.fromkeys(self.variables[name].type for name in names))

    def reader(self, names):
        read, kinds = super().reader(names), self._kinds(names)

        def checked_read():
            # One FMI call per type, as an FMU component makes them.
            for kind in kinds:
                self.calls.append(f"get {kind}")
                self._check(self.get_status_at, "get", self.time)
            return read()
        return checked_read

    def writer(self, names):
        write, kinds = super().writer(names), self._kinds(names)

        def checked_write(values):
            for kind in kinds:
                self.calls.append(f"set {kind}")
                self._check(self.set_status_at, "set", self.time)
            write(values)
        return checked_write

    def do_step(self, time, step_size):
        self.calls.append("doStep")
        return super().do_step(time, step_size)

    # -- the compiled pass's view ------------------------------------------------------------------
    def fmi2_calls(self, outputs, inputs):
        by_vr = {info.value_reference: name for name, info in self.variables.items()}

        def groups(names, make):
            kinds: dict[str, list[int]] = {}
            for position, name in enumerate(names):
                kinds.setdefault(self.variables[name].type, []).append(position)
            entries = []
            for kind, positions in kinds.items():
                function = make(kind, [names[p] for p in positions])
                self._callbacks.append(function)
                address = ctypes.cast(function, ctypes.c_void_p).value
                entries.append((kind, address, [self.variables[names[p]].value_reference for p in positions], positions))
            return entries

        def make_get(kind, names):
            read = self.reader(names)

            def get(instance, vrs, count, values):
                try:
                    got = read()
                except ComponentError as error:
                    return error.status
                convert = float if kind == "Real" else int
                for i in range(count):
                    values[i] = convert(got[names.index(by_vr[vrs[i]])])
                return 0
            return _TYPES[kind][0](get)

        def make_set(kind, names):
            write = self.writer(names)

            def set_(instance, vrs, count, values):
                try:
                    write([values[i] for i in range(count)])
                except ComponentError as error:
                    return error.status
                return 0
            return _TYPES[kind][1](set_)

        def step(instance, time, step_size, no_prior):
            try:
                return self.do_step(time, step_size)
            except ComponentError as error:
                return error.status

        do_step = DO_STEP(step)
        self._callbacks.append(do_step)
        return Fmi2Calls(0, ctypes.cast(do_step, ctypes.c_void_p).value, groups(outputs, make_get),
                         groups(inputs, make_set) if inputs else [])
