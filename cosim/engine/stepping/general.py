"""The general executor: any coupling, any rates, with or without a per-step time limit, a base
step (or a coupling's own longer step) at a time. The other executors must give exactly what
this one gives.
"""

from __future__ import annotations

from cosim.engine.stepping.state import Executor, RunState

__all__ = ["GeneralExecutor"]


class GeneralExecutor(Executor):
    """Carries any coupling out in Python: :meth:`Coupling.advance` until the count is done,
    each row recorded through the run state. It honours the run's time limit (every doStep
    goes through :func:`cosim.engine.stepping.calls.do_step`)."""

    def __init__(self, coupling) -> None:
        self.coupling = coupling
        self.block = coupling.block or 1

    def advance(self, state: RunState, count: int) -> None:
        advance, record = self.coupling.advance, state.record
        while count > 0:
            rows = advance(state, count)
            record(rows)
            count -= len(rows)
