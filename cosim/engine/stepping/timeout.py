"""A component's doStep under a wall-clock limit."""

from __future__ import annotations

import signal
import threading

from cosim.errors import ComponentError
from cosim.fmi import Component

__all__ = ["timed_step"]


def timed_step(component: Component, start: float, length: float, limit: float) -> int:
    """``component.do_step(start, length)`` stopped after ``limit`` seconds.

    SIGALRM interrupts Python code (pythonfmu FMUs, mocks) in the main thread; elsewhere the
    step runs without a limit, and a native FMU stuck in C cannot be interrupted in process.

    Raises
    ------
    ComponentError
        When the limit passes, naming it.
    """
    if threading.current_thread() is not threading.main_thread():
        return component.do_step(start, length)
    expired = []

    def alarm(signum, frame):
        expired.append(True)
        raise TimeoutError

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        return component.do_step(start, length)
    except (TimeoutError, ComponentError) as error:
        if expired:
            raise ComponentError(component.name, "doStep", start,
                                 f"no answer within the per-step limit of {limit!r} s", None,
                                 component.log_messages()) from None
        raise error
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
