"""The hoisted executor: single-rate Gauss-Seidel in Python with every lookup hoisted out of the
loop. It gives what the general executor gives for that coupling
(:class:`cosim.engine.coupling.gauss_seidel.GaussSeidel`), as the compiled executor does.
"""

from __future__ import annotations

import math

from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.engine.stepping.state import Executor, RunState
from cosim.errors import TerminationRequested

__all__ = ["HoistedExecutor", "hoisted_applies"]


def hoisted_applies(state: RunState, coupling) -> bool:
    """Whether :class:`HoistedExecutor` can carry ``coupling`` out on ``state``: a coupling that
    admits it (Gauss-Seidel), single-rate, no time limit."""
    return coupling.hoistable and not state.step_timeout and all(p.multiple == 1 for p in state.ports.values())


class HoistedExecutor(Executor):
    """Single-rate Gauss-Seidel without a time limit: exactly what the coupling's
    :meth:`~cosim.engine.coupling.gauss_seidel.GaussSeidel.step` does, with the wiring laid out
    once as a plan of bound methods and source positions (see :func:`hoisted_applies`)."""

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
            state.complete_step()

