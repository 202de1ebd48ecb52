"""The general Python pass: Gauss-Seidel or Jacobi, single- or multi-rate, with or without a
per-step time limit. The other passes must give exactly what this one gives.

Its functions take the :class:`~cosim.engine.stepping.state.RunState` they advance.
"""

from __future__ import annotations

import math
from typing import Callable

from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.engine.stepping.ports import Port, input_values
from cosim.engine.stepping.state import RunState, SteppingPass
from cosim.engine.stepping.timeout import timed_step
from cosim.errors import TerminationRequested

__all__ = ["GeneralPass", "do_step", "step_component", "iterate"]


def do_step(state: RunState, name: str, port: Port, start: float, length: float, values: dict[str, list],
            before_step: Callable[[], None] | None = None) -> list:
    """Set inputs from ``values``, step one component, read and check its outputs
    (``before_step``, when given, runs between setting the inputs and the doStep)."""
    if port.write is not None:
        port.write(input_values(port, values))
    if before_step is not None:
        before_step()
    component = port.component
    try:
        if state.step_timeout:
            status = timed_step(component, start, length, state.step_timeout)
        else:
            status = component.do_step(start, length)
    except TerminationRequested as request:
        if not state.finished_terminating(port, request):
            raise
        status = 0  # the step is complete: its outputs are read and recorded, then the run ends
    if status == 1:
        record_warning(state.warnings, state.stop_on_warning, name, port, start)
    outputs = port.read()
    # One sum finds any NaN or infinity among the Reals (an overflowing sum is re-checked).
    if not math.isfinite(sum([outputs[i] for i in port.real_positions])):
        fail_non_finite(name, port, start, outputs)
    return outputs


def step_component(state: RunState, name: str, port: Port, begin: int, end: int, values: dict[str, list]) -> list:
    """Step ``name`` from sample ``begin`` to sample ``end``; returns its outputs."""
    start = state.time_at(begin)
    outputs = do_step(state, name, port, start, state.time_at(end) - start, values)
    port.last_end = end
    return outputs


def iterate(state: RunState, n: int) -> None:
    """One base step of the coupling algorithm, from sample n to n + 1 (the clock and the
    recording are the caller's)."""
    final = state.steps
    ports, published, pending = state.ports, state.published, state.pending
    if state.coupling == "jacobi":
        snapshot = {name: list(values) for name, values in published.items()}
        for name, port in ports.items():
            if n % port.multiple == 0:
                end = min(n + port.multiple, final)
                pending[name] = (end, step_component(state, name, port, n, end, snapshot))
    else:
        for name in state.order:
            port = ports[name]
            if port.steps_at_end:
                if (n + 1) % port.multiple == 0 or n + 1 == final:
                    published[name] = step_component(state, name, port, port.last_end, n + 1, published)
            elif n % port.multiple == 0:
                end = min(n + port.multiple, final)
                outputs = step_component(state, name, port, n, end, published)
                if end == n + 1:
                    published[name] = outputs
                else:
                    pending[name] = (end, outputs)
    for name, (end, outputs) in list(pending.items()):
        if end == n + 1:
            published[name] = outputs
            del pending[name]


class GeneralPass(SteppingPass):
    """Any coupling, any rates, with or without a per-step time limit: :func:`iterate`, a base
    step at a time."""

    def advance(self, state: RunState, count: int) -> None:
        for _ in range(count):
            iterate(state, state.index)
            state.index += 1
            state.record()
