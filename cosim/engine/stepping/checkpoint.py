"""Every component's state saved at once, to go back to: the one helper of the passes that step
again (discard retries, the iterative coupling's loops, the error estimate, step control).

A :class:`Checkpoint` saves the state of each component it is given, in order; it can put them
all back as often as needed, and discards the saved states once (an FMU that fails to discard
one has nothing more to say about it: the run goes on). The run's published values are a
separate, plain copy (:func:`published_copy`, :func:`restore_published`), since not every user
restores them with the states.
"""

from __future__ import annotations

from cosim.engine.stepping.state import RunState
from cosim.errors import ComponentError

__all__ = ["Checkpoint", "published_copy", "restore_published"]


class Checkpoint:
    """The states of ``components`` (name to component), saved when made.

    Used as a context manager, it discards the states on leaving, whatever happened.
    """

    def __init__(self, components: dict) -> None:
        self.components = components
        self.states = {name: component.save_state() for name, component in components.items()}

    def restore(self, names=None) -> None:
        """Put the saved states back (of ``names`` only, when given)."""
        for name in self.components if names is None else names:
            self.components[name].restore_state(self.states[name])

    def discard(self) -> None:
        """Free every saved state; a component that fails to is let be."""
        for name, component in self.components.items():
            try:
                component.discard_state(self.states[name])
            except ComponentError:
                pass

    def __enter__(self) -> Checkpoint:
        return self

    def __exit__(self, *exception) -> None:
        self.discard()


def published_copy(state: RunState) -> dict[str, list]:
    """A copy of every component's published outputs."""
    return {name: list(values) for name, values in state.published.items()}


def restore_published(state: RunState, copy: dict[str, list]) -> None:
    """Make ``copy`` (of :func:`published_copy`) the published outputs again, in place."""
    state.published.clear()
    state.published.update({name: list(values) for name, values in copy.items()})
