"""The coupling error, estimated as the run goes (``--error-estimate``): Richardson extrapolation
from a second solution at half the step, carried along by rolling the FMUs back and forth.

The run is the one at step h, number for number. Beside it, the same system is carried at h/2:
at each macro step every component is stepped once over [t, t + h] (the run), its state saved,
then put back to the half-step solution's state at t and stepped twice over h/2, that state
saved, and the run's state restored. The explicit couplings are first order in h (each input
held over a step), so at every communication point

    error of the run  ~  C h  ~  2 (y_h - y_h/2)

which is recorded per Real output as the column ``INSTANCE.OUTPUT:error`` [the output's unit]:
an estimate of how far each value is from the limit of small steps, from one run. It needs
every component to save and restore its state and a single-rate system; it costs three steps
and four state copies per macro step, in the Python pass.
"""

from __future__ import annotations

import numpy as np

from cosim.engine.stepping.checkpoint import Checkpoint, published_copy, restore_published
from cosim.engine.stepping.single_rate import single_rate_pass
from cosim.engine.stepping.state import RunState, SteppingPass, rollback_problems
from cosim.errors import SystemDescriptionError

__all__ = ["EstimatingPass", "check_estimate", "ORDER"]

ORDER = 1  # the coupling's order in the step: inputs held over each step


def check_estimate(components: dict, multiples: dict[str, int], coupling: str) -> None:
    """Refuse what the estimate cannot do.

    Raises
    ------
    SystemDescriptionError
    """
    problems = rollback_problems(components, multiples, "the estimate is for single-rate systems")
    if coupling == "iterative":
        problems.append("the iterative coupling (estimate a Gauss-Seidel or Jacobi run)")
    problems += [f"{name} cannot vary its communication step (canHandleVariableCommunicationStepSize = false): the half steps "
                 f"would change it" for name, component in components.items()
                 if component.capability("canHandleVariableCommunicationStepSize") is False]
    if problems:
        raise SystemDescriptionError(["--error-estimate: " + p for p in problems])


class EstimatingPass(SteppingPass):
    """Single-rate Gauss-Seidel or Jacobi, with the half-step solution carried alongside."""

    def __init__(self, state: RunState) -> None:
        self.components = {name: port.component for name, port in state.ports.items()}
        self.reals = {name: list(port.real_positions) for name, port in state.ports.items()}
        self.columns = [f"{name}.{state.ports[name].outputs[i]}:error" for name in state.ports for i in self.reals[name]]
        self.rows: list[np.ndarray] = [np.zeros(len(self.columns))]
        state.notes["coupling_error"] = self
        # The half-step solution starts where the run starts.
        self.fine = Checkpoint(self.components)
        self.fine_published = published_copy(state)

    def _swap(self, state: RunState, into: Checkpoint, published: dict) -> Checkpoint:
        """Save every component's state (returned), then restore ``into`` and its published values."""
        saved = Checkpoint(self.components)
        into.restore()
        restore_published(state, published)
        return saved

    def advance(self, state: RunState, count: int) -> None:
        for _ in range(count):
            n = state.index
            start, end = state.time_at(n), state.time_at(n + 1)
            length = end - start
            single_rate_pass(state, start, length)
            coarse = published_copy(state)
            run = self._swap(state, self.fine, self.fine_published)
            self.fine.discard()
            half = start + 0.5 * length
            single_rate_pass(state, start, half - start)
            single_rate_pass(state, half, end - half)
            fine_published = published_copy(state)
            self.fine = self._swap(state, run, coarse)
            self.fine_published = fine_published
            run.discard()
            factor = 2.0**ORDER / (2.0**ORDER - 1.0)
            self.rows.append(np.array([factor * (float(coarse[name][i]) - float(fine_published[name][i]))
                                       for name in self.reals for i in self.reals[name]]))
            state.index = n + 1
            for port in state.ports.values():
                port.last_end = state.index
            state.record()

    def columns_of(self, rows: int) -> dict[str, np.ndarray]:
        """The estimates of the first ``rows`` recorded points, by column name."""
        table = np.array(self.rows[:rows]) if rows else np.zeros((0, len(self.columns)))
        return {name: table[:, j] for j, name in enumerate(self.columns)}
