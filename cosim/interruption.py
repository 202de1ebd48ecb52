"""Whether the user asked the command to stop (Ctrl-C), for loops whose runs may hide it.

A Ctrl-C raises KeyboardInterrupt wherever Python is at the time. Inside an FMU's own Python
code (pythonfmu) it comes back as that FMU's failure, an ordinary failed run to a study that
runs its runs in this process; such a loop asks :func:`raise_if_requested` after each run. The
command line's signal handler records each request (:func:`record`).
"""

from __future__ import annotations

__all__ = ["record", "requested", "clear", "raise_if_requested"]

_requests: list[int] = []  # the signals received since the command started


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
