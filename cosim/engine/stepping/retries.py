"""The retrying executor: a base step that, on a Discard, restores every component and retries
as 2, 4, 8 ... sub-steps of its coupling (:meth:`Coupling.sub_step`)."""

from __future__ import annotations

from cosim.engine.stepping.checkpoint import Checkpoint, published_copy, restore_published
from cosim.engine.stepping.state import Executor, RunState, rollback_problems
from cosim.errors import ComponentError, SystemDescriptionError, TerminationRequested

__all__ = ["RetryingExecutor", "check_retries", "step_with_retries"]


def check_retries(components: dict, multiples: dict[str, int]) -> None:
    """Refuse what discard retries cannot do: a component that cannot save its state, or a
    multi-rate system (the pass steps every component over each sub-step).

    Raises
    ------
    SystemDescriptionError
    """
    problems = rollback_problems(components, multiples, "a retry steps every component over each sub-step")
    if problems:
        raise SystemDescriptionError(["discard retries need every component to save its state in a single-rate system: "
                                      + "; ".join(problems)])


def step_with_retries(state: RunState, coupling, retries: int) -> None:
    """Base step ``state.index`` of ``coupling`` with up to ``retries`` halvings (the clock and
    the recording are the caller's).

    Raises
    ------
    ComponentError
        When the last level fails too, or on any failure other than a Discard.
    """
    start, end = state.time_at(state.index), state.time_at(state.index + 1)
    with Checkpoint({name: port.component for name, port in state.ports.items()}) as saved:
        published = published_copy(state)
        for level in range(retries + 1):
            pieces = 2**level
            try:
                for piece in range(pieces):
                    a = start + (end - start) * piece / pieces
                    b = end if piece == pieces - 1 else start + (end - start) * (piece + 1) / pieces
                    coupling.sub_step(state, a, b - a)
                if level:
                    state.warnings.append(f"t = {start!r} s: step retried as {pieces} sub-steps after a Discard")
                return
            except ComponentError as error:
                # A Discard that asks to end the simulation is not retried: the run ends.
                if error.status != 2 or isinstance(error, TerminationRequested) or level == retries:
                    raise
                saved.restore()
                restore_published(state, published)


class RetryingExecutor(Executor):
    """Single-rate, every component able to save its state: each base step of ``coupling`` is
    retried as 2, 4, ... sub-steps after a Discard, up to ``retries`` halvings. A coupling that
    cannot step over an arbitrary interval (:attr:`Coupling.sub_steps`) is refused when the
    executor is chosen."""

    def __init__(self, coupling, retries: int) -> None:
        self.coupling, self.retries = coupling, retries

    def advance(self, state: RunState, count: int) -> None:
        state.finish_terminating_steps = False  # a sub-step is not the base step a row records
        for _ in range(count):
            step_with_retries(state, self.coupling, self.retries)
            for port in state.ports.values():
                port.last_end = state.index + 1
            state.complete_step()
