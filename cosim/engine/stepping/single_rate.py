"""Single-rate passes in Python: every component steps every base step.

:class:`HoistedPass` is the Python pass of single-rate Gauss-Seidel without a time limit, with
every lookup hoisted out of the loop (it gives what :func:`cosim.engine.stepping.general.iterate`
gives, as the compiled pass does). :func:`single_rate_pass` steps any single-rate system over an
arbitrary interval, for the discard retries' sub-steps.
"""

from __future__ import annotations

import math

from cosim.engine.stepping.general import do_step
from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.engine.stepping.state import RunState, SteppingPass
from cosim.errors import TerminationRequested

__all__ = ["HoistedPass", "hoisted_applies", "single_rate_pass"]


def hoisted_applies(state: RunState) -> bool:
    """Whether :class:`HoistedPass` can step ``state``: single-rate Gauss-Seidel, no time limit."""
    return state.coupling == "gauss-seidel" and not state.step_timeout and all(p.multiple == 1 for p in state.ports.values())


class HoistedPass(SteppingPass):
    """Single-rate Gauss-Seidel without a time limit: exactly what
    :func:`cosim.engine.stepping.general.iterate` does, with the wiring laid out once as a plan
    of bound methods and source positions (see :func:`hoisted_applies`)."""

    def __init__(self, state: RunState) -> None:
        published = state.published
        self._plan = []
        for name in state.order:
            port = state.ports[name]
            sources = [(published, instance, index, factor, offset, scaled)
                       for instance, index, factor, offset, scaled in port.sources]
            self._plan.append((name, port, port.write, port.component.do_step, port.read, port.real_positions, sources))

    def advance(self, state: RunState, count: int) -> None:
        plan, published = self._plan, state.published
        warnings, stop_on_warning = state.warnings, state.stop_on_warning
        isfinite = math.isfinite
        for _ in range(count):
            start = state.start + state.index * state.step_size
            length = state.time_at(state.index + 1) - start
            end = state.index + 1
            for name, port, write, step, read, reals, sources in plan:
                if write is not None:
                    write([p[i][k] * f + o if scaled else p[i][k] for p, i, k, f, o, scaled in sources])
                try:
                    warned = step(start, length) == 1
                except TerminationRequested as request:
                    if not state.finished_terminating(port, request):
                        raise
                    warned = False
                if warned:
                    record_warning(warnings, stop_on_warning, name, port, start)
                outputs = read()
                if not isfinite(sum([outputs[i] for i in reals])):
                    fail_non_finite(name, port, start, outputs)
                published[name] = outputs
                port.last_end = end
            state.index = end
            state.record()


def single_rate_pass(state: RunState, start: float, length: float) -> None:
    """One step of every component over ``[start, start + length]`` (single-rate systems)."""
    ports, published = state.ports, state.published
    if state.coupling == "jacobi":
        snapshot = {name: list(values) for name, values in published.items()}
        fresh = {}
        for name, port in ports.items():
            fresh[name] = do_step(state, name, port, start, length, snapshot)
        published.update(fresh)
    else:
        for name in state.order:
            published[name] = do_step(state, name, ports[name], start, length, published)
