"""The ctypes side of ``gauss_seidel.c``: the compiled pass (Gauss-Seidel and Jacobi, single-
and multi-rate).

:class:`CompiledPass` lays the master's wiring out as C structures once (value references,
positions, connection sources and buffers), then runs any number of base steps in one call.
It keeps every array it hands to C alive for as long as it lives.
"""

from __future__ import annotations

import ctypes

import numpy as np

from cosim.fmi.native_calls import NativeCalls

__all__ = ["CALL_NAMES", "DONE", "ELEMENT_TYPES", "FAILED", "NON_FINITE", "TERMINATE", "WARNING", "CompiledPass",
           "StepReport"]

# Element types of the FMU-side value buffers, as gauss_seidel.c numbers them, with their ctypes.
ELEMENT_TYPES = {
    "float64": (0, ctypes.c_double), "float32": (1, ctypes.c_float),
    "int8": (2, ctypes.c_int8), "int16": (3, ctypes.c_int16), "int32": (4, ctypes.c_int32),
    "uint8": (5, ctypes.c_uint8), "uint16": (6, ctypes.c_uint16), "uint32": (7, ctypes.c_uint32),
    "fmi2Boolean": (8, ctypes.c_int), "bool": (9, ctypes.c_bool),
}
DONE, FAILED, WARNING, NON_FINITE, TERMINATE = 0, 1, 2, 3, 4
CALL_NAMES = ("set", "doStep", "get")


class _Group(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("function", ctypes.c_void_p), ("vrs", ctypes.POINTER(ctypes.c_uint)),
                ("count", ctypes.c_size_t), ("positions", ctypes.POINTER(ctypes.c_int)), ("buffer", ctypes.c_void_p),
                ("last", ctypes.c_void_p), ("held", ctypes.c_int)]


class _Component(ctypes.Structure):
    _fields_ = [("version", ctypes.c_int), ("instance", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("n_outputs", ctypes.c_int), ("outputs", ctypes.POINTER(ctypes.c_double)),
                ("n_inputs", ctypes.c_int), ("inputs", ctypes.POINTER(ctypes.c_double)),
                ("source_component", ctypes.POINTER(ctypes.c_int)), ("source_output", ctypes.POINTER(ctypes.c_int)),
                ("factor", ctypes.POINTER(ctypes.c_double)), ("offset", ctypes.POINTER(ctypes.c_double)),
                ("scaled", ctypes.POINTER(ctypes.c_int)),
                ("n_get", ctypes.c_int), ("get", ctypes.POINTER(_Group)),
                ("n_set", ctypes.c_int), ("set", ctypes.POINTER(_Group)),
                ("n_reals", ctypes.c_int), ("reals", ctypes.POINTER(ctypes.c_int)),
                ("multiple", ctypes.c_int), ("steps_at_end", ctypes.c_int), ("last_end", ctypes.c_long),
                ("pending_end", ctypes.c_long), ("pending", ctypes.POINTER(ctypes.c_double))]


class StepReport(ctypes.Structure):
    """How a :meth:`CompiledPass.run` ended: ``code`` (DONE, FAILED, WARNING, NON_FINITE, TERMINATE), the
    ``component`` (declaration index), the ``call`` (index into CALL_NAMES), the FMI ``status``,
    the number of ``steps`` completed and recorded, the samples ``begin`` to ``end`` of the
    step of that component that failed or warned, and for a request to end the simulation the
    FMU's ``last`` successful time [s]."""

    _fields_ = [("code", ctypes.c_int), ("component", ctypes.c_int), ("call", ctypes.c_int),
                ("status", ctypes.c_int), ("steps", ctypes.c_long), ("begin", ctypes.c_long), ("end", ctypes.c_long),
                ("last", ctypes.c_double)]


def _array(ctype, values):
    return (ctype * max(len(values), 1))(*values)


class CompiledPass:
    """The wiring of a Gauss-Seidel or Jacobi system, ready for ``hc_run``.

    Parameters
    ----------
    library : ctypes.CDLL
        The compiled ``gauss_seidel.c``.
    calls : list of NativeCalls
        Per component, in declaration order (the order of the recorded columns).
    output_kinds : list of list of str
        Per component, the type of each output (``Real``, ``Integer``, ``Boolean``).
    sources : list of list of (component index, output index, factor, offset, scaled)
        Per component, the source of each input, in the order of its writer.
    order : list of int
        The stepping order, as declaration indices (Jacobi: the declaration order).
    jacobi : bool
        Every input from the values published at the start of the step.
    multiples : list of int, optional
        Per component, the base steps per step of its own (all 1 by default).
    steps_at_end : list of bool, optional
        Per component, whether it has direct feedthrough (Gauss-Seidel steps it when its step
        ends); all False by default.
    """

    def __init__(self, library: ctypes.CDLL, calls: list[NativeCalls], output_kinds: list[list[str]],
                 sources: list[list[tuple[int, int, float, float, bool]]], order: list[int], jacobi: bool = False,
                 multiples: list[int] | None = None, steps_at_end: list[bool] | None = None) -> None:
        self._run = library.hc_run
        self._run.restype = ctypes.c_int
        self._hold = library.hc_hold
        self._hold.restype = None
        self._keep: list = []
        self._set_groups: list = []  # (count, groups) of every component's set calls
        self.output_kinds = output_kinds
        self.width = 1 + sum(len(kinds) for kinds in output_kinds)
        self._outputs = [np.zeros(max(len(kinds), 1)) for kinds in output_kinds]
        self._pending = [np.zeros(max(len(kinds), 1)) for kinds in output_kinds]
        self._components = (_Component * len(calls))()
        multiples = multiples or [1] * len(calls)
        steps_at_end = steps_at_end or [False] * len(calls)
        for index, (call, kinds, feeds) in enumerate(zip(calls, output_kinds, sources)):
            component = self._component(call, kinds, feeds, self._outputs[index])
            component.multiple, component.steps_at_end = multiples[index], int(steps_at_end[index])
            component.last_end, component.pending_end = 0, -1
            component.pending = self._pending[index].ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            self._components[index] = component
        self._order = _array(ctypes.c_int, order)
        self._warned = _array(ctypes.c_int, [0] * len(calls))
        self.jacobi = jacobi
        self._snapshot = (ctypes.c_double * (self.width - 1 or 1))() if jacobi else None
        self.report = StepReport()

    def _groups(self, entries) -> tuple[int, ctypes.Array]:
        groups = (_Group * max(len(entries), 1))()
        for slot, (element, function, vrs, positions) in enumerate(entries):
            code, ctype = ELEMENT_TYPES[element]
            vr_array = _array(ctypes.c_uint, vrs)
            position_array = _array(ctypes.c_int, positions)
            buffer, last = (ctype * max(len(vrs), 1))(), (ctype * max(len(vrs), 1))()
            self._keep += [vr_array, position_array, buffer, last]
            groups[slot] = _Group(code, function, vr_array, len(vrs), position_array, ctypes.cast(buffer, ctypes.c_void_p),
                                  ctypes.cast(last, ctypes.c_void_p), 0)
        self._keep.append(groups)
        return len(entries), groups

    def _component(self, call: NativeCalls, kinds: list[str], feeds, outputs: np.ndarray) -> _Component:
        n_get, get = self._groups(call.get)
        n_set, set_ = self._groups(call.set)
        self._set_groups.append((n_set, set_))
        inputs = np.zeros(max(len(feeds), 1))
        arrays = [
            _array(ctypes.c_int, [f[0] for f in feeds]), _array(ctypes.c_int, [f[1] for f in feeds]),
            _array(ctypes.c_double, [f[2] for f in feeds]), _array(ctypes.c_double, [f[3] for f in feeds]),
            _array(ctypes.c_int, [int(f[4]) for f in feeds]),
            _array(ctypes.c_int, [i for i, kind in enumerate(kinds) if kind == "Real"]),
        ]
        self._keep += [inputs, *arrays]
        double_pointer = ctypes.POINTER(ctypes.c_double)
        return _Component(call.version, call.instance, call.do_step, len(kinds), outputs.ctypes.data_as(double_pointer),
                          len(feeds), inputs.ctypes.data_as(double_pointer), *arrays[:5], n_get, get, n_set, set_,
                          sum(kind == "Real" for kind in kinds), arrays[5])

    def forget_inputs(self) -> None:
        """Make the next set of every input go through: something other than this pass (a
        ``Master.set``) may have changed what the FMUs hold. The pass skips a set call whose
        values are, bit for bit, those of the group's last call."""
        for count, groups in self._set_groups:
            for slot in range(count):
                groups[slot].held = 0

    def hold_inputs(self, index: int, values: list) -> None:
        """Component ``index`` holds these input values (in its writer's order), set before
        the pass took over: a first set of the same values is skipped."""
        buffer = (ctypes.c_double * max(len(values), 1))(*[float(v) for v in values])
        self._hold(ctypes.byref(self._components[index]), buffer)

    def publish(self, index: int, values: list) -> None:
        """Set component ``index``'s published outputs (before a run: its values so far)."""
        self._outputs[index][:len(values)] = values

    def published(self, index: int) -> list:
        """Component ``index``'s published outputs as Python values (float, int, bool by type)."""
        return self.typed(index, self._outputs[index].tolist())

    def typed(self, index: int, values: list[float]) -> list:
        """``values`` (doubles, one per output of component ``index``) as float, int or bool by type."""
        return [value if kind == "Real" else (value != 0.0) if kind == "Boolean" else int(value)
                for value, kind in zip(values, self.output_kinds[index])]

    def warned(self) -> list[tuple[int, int]]:
        """``(declaration index, first sample of the step)`` of each component whose doStep
        warned in the last base step run."""
        return [(i, self._warned[i] - 1) for i in range(len(self.output_kinds)) if self._warned[i]]

    def last_end(self, index: int) -> int:
        """The base step at which component ``index``'s last completed step ended."""
        return self._components[index].last_end

    def pending(self, index: int) -> tuple[int, list] | None:
        """``(end, outputs)`` of component ``index``'s step whose outputs are not published yet."""
        end = self._components[index].pending_end
        return None if end < 0 else (end, self.pending_values(index))

    def pending_values(self, index: int) -> list:
        """What component ``index`` last read into its buffer for steps that end later."""
        return self.typed(index, self._pending[index].tolist())

    def run(self, start: float, step: float, stop: float, total: int, first: int, count: int,
            stop_on_warning: bool, rows: np.ndarray) -> StepReport:
        """Run base steps ``first .. first + count - 1``, recording into ``rows`` (count x width).

        Returns the report; its ``steps`` rows of ``rows`` are filled.
        """
        if rows.shape != (count, self.width) or rows.dtype != np.float64 or not rows.flags.c_contiguous:
            raise ValueError(f"rows must be a C-contiguous float64 array of shape ({count}, {self.width})")
        self._run(self._components, ctypes.c_int(len(self.output_kinds)), self._order, ctypes.c_double(start),
                  ctypes.c_double(step), ctypes.c_double(stop), ctypes.c_long(total), ctypes.c_long(first),
                  ctypes.c_long(count), ctypes.c_int(int(stop_on_warning)),
                  rows.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), ctypes.c_int(self.width), self._warned,
                  self._snapshot, ctypes.byref(self.report))
        return self.report
