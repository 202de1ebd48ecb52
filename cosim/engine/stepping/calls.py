"""One component's step as every coupling and executor makes it: set its inputs, doStep (under
the run's time limit, if any), read and check its outputs."""

from __future__ import annotations

import math
from collections.abc import Callable

from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.engine.stepping.ports import Port, input_values
from cosim.engine.stepping.state import RunState
from cosim.engine.stepping.timeout import timed_step
from cosim.errors import TerminationRequested

__all__ = ["do_step", "step_component"]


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
