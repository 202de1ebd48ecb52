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
and four state copies per macro step, in the Python executor.
"""

from __future__ import annotations

from cosim.engine.coupling.base import Coupling
from cosim.engine.stepping.checkpoint import Checkpoint, published_copy, restore_published
from cosim.engine.stepping.state import Row, RunState, rollback_problems
from cosim.errors import SystemDescriptionError

__all__ = ["ErrorEstimate", "ORDER"]

ORDER = 1  # the coupling's order in the step: inputs held over each step


class ErrorEstimate(Coupling):
    """A single-rate Gauss-Seidel or Jacobi run (``inner``), with the half-step solution carried
    alongside and the estimate recorded in columns of its own."""

    python_reason = "the error estimate (the half-step solution carried alongside)"

    @classmethod
    def check(cls, components: dict, multiples: dict[str, int], inner: type[Coupling]) -> None:
        """Refuse what the estimate cannot do over the coupling ``inner``.

        Raises
        ------
        SystemDescriptionError
        """
        problems = rollback_problems(components, multiples, "the estimate is for single-rate systems")
        if not inner.sub_steps:
            problems.append(f"the {inner.name} coupling (estimate a Gauss-Seidel or Jacobi run)")
        problems += [f"{name} cannot vary its communication step (canHandleVariableCommunicationStepSize = false): the half steps "
                     f"would change it" for name, component in components.items()
                     if component.capability("canHandleVariableCommunicationStepSize") is False]
        if problems:
            raise SystemDescriptionError(["--error-estimate: " + p for p in problems])

    def __init__(self, inner: Coupling, state: RunState) -> None:
        self.inner = inner
        self.components = {name: port.component for name, port in state.ports.items()}
        self.reals = {name: list(port.real_positions) for name, port in state.ports.items()}
        self.columns = [f"{name}.{state.ports[name].outputs[i]}:error" for name in state.ports for i in self.reals[name]]
        self._estimate: list[float] = []
        # The half-step solution starts where the run starts.
        self.fine = Checkpoint(self.components)
        self.fine_published = published_copy(state)

    def _swap(self, state: RunState, into: Checkpoint, published: dict) -> Checkpoint:
        """Save every component's state (returned), then restore ``into`` and its published values."""
        saved = Checkpoint(self.components)
        into.restore()
        restore_published(state, published)
        return saved

    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        start, end = state.time_at(n), state.time_at(n + 1)
        length = end - start
        inner = self.inner
        inner.sub_step(state, start, length)
        coarse = published_copy(state)
        run = self._swap(state, self.fine, self.fine_published)
        self.fine.discard()
        half = start + 0.5 * length
        inner.sub_step(state, start, half - start)
        inner.sub_step(state, half, end - half)
        fine_published = published_copy(state)
        self.fine = self._swap(state, run, coarse)
        self.fine_published = fine_published
        run.discard()
        factor = 2.0**ORDER / (2.0**ORDER - 1.0)
        self._estimate = [factor * (float(coarse[name][i]) - float(fine_published[name][i]))
                          for name in self.reals for i in self.reals[name]]
        for port in state.ports.values():
            port.last_end = n + 1

    def advance(self, state: RunState, available: int) -> list[Row]:
        n = state.index
        self.step(state, n)
        return [state.row(n + 1, self._estimate)]

    def metadata(self) -> dict:
        return self.inner.metadata()
