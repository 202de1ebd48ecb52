"""Gauss-Seidel: each component in the stepping order, from the newest published values.

Along a chain plant -> controller the controller's output at t + h is computed from the
plant's state at t + h, with no delay. Multi-rate: a component with ``step_multiple = m``
steps every m base steps; one without direct feedthrough (a plant) takes its inputs at the
start of its step and holds them, one with direct feedthrough (a controller) is stepped when
its step ends, so it samples its inputs at that instant and acts as a zero-delay sampled
controller of period m * step. Outputs become visible at the end of the component's own step.
"""

from __future__ import annotations

from cosim.engine.coupling.base import Coupling, publish_due
from cosim.engine.stepping.calls import do_step, step_component
from cosim.engine.stepping.state import RunState

__all__ = ["GaussSeidel"]


class GaussSeidel(Coupling):
    """Sequential coupling in the order derived from direct feedthrough (or given)."""

    name = "gauss-seidel"
    loop_rule = "refuse"
    compiled_scheme = "gauss-seidel"
    hoistable = True
    sub_steps = True

    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        final, ports, published, pending = state.steps, state.ports, state.published, state.pending
        for name in state.order:
            port = ports[name]
            multiple = port.multiple if multiples is None else multiples[name]
            if port.steps_at_end:
                if (n + 1) % multiple == 0 or n + 1 == final:
                    published[name] = step_component(state, name, port, port.last_end, n + 1, published)
            elif n % multiple == 0:
                end = min(n + multiple, final)
                outputs = step_component(state, name, port, n, end, published)
                if end == n + 1:
                    published[name] = outputs
                else:
                    pending[name] = (end, outputs)
        publish_due(state, n)

    def sub_step(self, state: RunState, start: float, length: float) -> None:
        ports, published = state.ports, state.published
        for name in state.order:
            published[name] = do_step(state, name, ports[name], start, length, published)
