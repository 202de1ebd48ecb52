"""Whether the user asked the command to stop (Ctrl-C), for loops whose runs may hide it.

A Ctrl-C raises KeyboardInterrupt wherever Python is at the time. Inside an FMU's own Python
code (pythonfmu) it comes back as that FMU's failure, an ordinary failed run to a study that
runs its runs in this process; such a loop asks :func:`raise_if_requested` after each run. The
command line's signal handler records each request (:func:`record`).
"""

from __future__ import annotations

import contextlib

__all__ = ["record", "requested", "clear", "raise_if_requested", "deferred", "deferring"]

_requests: list[int] = []  # the signals received since the command started
_depth = [0]  # how many deferred() blocks the main thread is in


def record(signum: int) -> None:
    """Note that signal ``signum`` asked the command to stop."""
    _requests.append(signum)


def requested() -> bool:
    """Whether a stop was asked since :func:`clear`."""
    return bool(_requests)


def clear() -> None:
    """Forget earlier requests (at the start of a command)."""
    _requests.clear()


def raise_if_requested() -> None:
    """Raise KeyboardInterrupt if a stop was asked, however the run that saw it ended."""
    if _requests:
        raise KeyboardInterrupt


def deferring() -> bool:
    """Whether a Ctrl-C is to be recorded only, and raised when the current :func:`deferred` block ends."""
    return _depth[0] > 0


@contextlib.contextmanager
def deferred(raising: bool = True):
    """Inside, the command line's handler records a Ctrl-C without raising it; the block's end
    raises it (KeyboardInterrupt) if one came meanwhile (``raising``; a clean-up that must go on
    after a Ctrl-C passes False).

    For the FMI calls that run an FMU's Python code under a C++ layer that does not survive a
    KeyboardInterrupt: pythonfmu's ``fmi2Instantiate`` crashed the process (SIGSEGV, seen
    once in some hundred Ctrl-Cs of an in-process sweep, under CPython 3.11.2). Such a call
    is short; a step, which may hang, stays interruptible.
    """
    before = len(_requests)
    _depth[0] += 1
    try:
        yield
    finally:
        _depth[0] -= 1
    if raising and len(_requests) > before:  # one came while it was held
        raise KeyboardInterrupt
