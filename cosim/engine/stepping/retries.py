"""Discard retries: a base step that, on a Discard, restores every component and retries as
2, 4, 8 ... sub-steps."""

from __future__ import annotations

from cosim.engine.stepping.single_rate import single_rate_pass
from cosim.errors import ComponentError, TerminationRequested

__all__ = ["step_with_retries"]


def step_with_retries(master) -> None:
    """Base step ``master.index`` with up to ``master.discard_retries`` halvings.

    Raises
    ------
    ComponentError
        When the last level fails too, or on any failure other than a Discard.
    """
    start, end = master.time_at(master.index), master.time_at(master.index + 1)
    saved = {name: c.save_state() for name, c in master.components.items()}
    published = {name: list(values) for name, values in master.published.items()}
    try:
        for level in range(master.discard_retries + 1):
            pieces = 2**level
            try:
                for piece in range(pieces):
                    a = start + (end - start) * piece / pieces
                    b = end if piece == pieces - 1 else start + (end - start) * (piece + 1) / pieces
                    single_rate_pass(master, a, b - a)
                if level:
                    master.warnings.append(f"t = {start!r} s: step retried as {pieces} sub-steps after a Discard")
                return
            except ComponentError as error:
                # A Discard that asks to end the simulation is not retried: the run ends.
                if error.status != 2 or isinstance(error, TerminationRequested) or level == master.discard_retries:
                    raise
                for name, component in master.components.items():
                    component.restore_state(saved[name])
                # In place: the hoisted and compiled passes hold this dictionary.
                master.published.clear()
                master.published.update({name: list(values) for name, values in published.items()})
    finally:
        for name, component in master.components.items():
            try:
                component.discard_state(saved[name])
            except ComponentError:
                pass
