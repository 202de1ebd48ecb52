"""Jacobi: every component from the values published at the step's start, in declaration order.

Each connection then holds its value over one step (one step of delay per connection), and an
algebraic loop needs no order. Multi-rate as Gauss-Seidel: a component steps every
``step_multiple`` base steps and its outputs become visible at the end of its own step.
"""

from __future__ import annotations

from cosim.engine.coupling.base import Coupling, publish_due
from cosim.engine.stepping.calls import do_step, step_component
from cosim.engine.stepping.state import RunState

__all__ = ["Jacobi"]


class Jacobi(Coupling):
    """Parallel coupling: all inputs from the previous communication point."""

    name = "jacobi"
    loop_rule = "declaration"
    compiled_scheme = "jacobi"
    sub_steps = True

    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        final, pending = state.steps, state.pending
        snapshot = {name: list(values) for name, values in state.published.items()}
        for name, port in state.ports.items():
            multiple = port.multiple if multiples is None else multiples[name]
            if n % multiple == 0:
                end = min(n + multiple, final)
                pending[name] = (end, step_component(state, name, port, n, end, snapshot))
        publish_due(state, n)

    def sub_step(self, state: RunState, start: float, length: float) -> None:
        published = state.published
        snapshot = {name: list(values) for name, values in published.items()}
        fresh = {}
        for name, port in state.ports.items():
            fresh[name] = do_step(state, name, port, start, length, snapshot)
        published.update(fresh)
