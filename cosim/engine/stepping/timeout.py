"""A component's doStep under a wall-clock limit.

Three cases, by where the FMU runs:

- **isolated** (:mod:`cosim.fmi.isolation`): the master waits for the child's answer at most
  the limit, then kills the child; the run stops with the usual step failure.
- **Python code in this process** (pythonfmu FMUs, mocks): SIGALRM interrupts it in the main
  thread; the run stops with the usual step failure.
- **native code in this process**: nothing can interrupt a C function from outside. A watchdog
  thread waits the limit and a grace period; if the call has still not returned it calls the
  hang handler (:func:`set_hang_handler`: the command line's saves the samples so far, marked
  incomplete), says what hung, and ends the process: a run that would never end is ended.
  ``isolate = true`` keeps the process.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable

from cosim.errors import ComponentError
from cosim.fmi import Component

__all__ = ["timed_step", "set_hang_handler", "HANG_GRACE", "EXIT_HUNG"]

HANG_GRACE = 1.0  # [s] after the limit, before a native call that has not returned ends the process
EXIT_HUNG = 1  # the exit code then: the command line's "a simulation failed"

_hang_handler: Callable[[ComponentError], None] | None = None


def set_hang_handler(handler: Callable[[ComponentError], None] | None) -> None:
    """Call ``handler(error)`` (from the watchdog thread) before a hung native FMU ends the
    process; the command line saves the partial result there. None removes it."""
    global _hang_handler
    _hang_handler = handler


class _Watchdog:
    """One thread per process that ends it when a step armed here outlives its deadline
    (cheaper than a thread per step: arming is a lock and a notify)."""

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self._armed: tuple[int, float, Callable[[], ComponentError]] | None = None
        self._count = 0
        threading.Thread(target=self._watch, name="step-watchdog", daemon=True).start()

    def arm(self, seconds: float, describe: Callable[[], ComponentError]) -> int:
        with self._condition:
            self._count += 1
            self._armed = (self._count, time.monotonic() + seconds, describe)
            self._condition.notify()
            return self._count

    def disarm(self, number: int) -> None:
        with self._condition:
            if self._armed is not None and self._armed[0] == number:
                self._armed = None

    def _watch(self) -> None:
        with self._condition:
            while True:
                if self._armed is None:
                    self._condition.wait()
                    continue
                _, deadline, describe = self._armed
                left = deadline - time.monotonic()
                if left > 0:
                    self._condition.wait(left)
                    continue
                error = describe()
                try:
                    if _hang_handler is not None:
                        _hang_handler(error)
                finally:
                    print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr, flush=True)
                    os._exit(EXIT_HUNG)


_watchdog: _Watchdog | None = None


def timed_step(component: Component, start: float, length: float, limit: float) -> int:
    """``component.do_step(start, length)`` stopped after ``limit`` seconds (see the module).

    Raises
    ------
    ComponentError
        When the limit passes, naming it.
    """
    global _watchdog
    bounded = getattr(component, "do_step_within", None)
    if bounded is not None:
        return bounded(start, length, limit)
    if threading.current_thread() is not threading.main_thread():
        return component.do_step(start, length)
    expired = []

    def alarm(signum, frame):
        expired.append(True)
        raise TimeoutError

    def hung() -> ComponentError:
        return ComponentError(component.name, "doStep", start,
                              f"no answer within the per-step limit of {limit!r} s, and native code in this process cannot be "
                              f"interrupted: the process ends (isolate = true runs the FMU in a process of its own)", None, [])

    if _watchdog is None:
        _watchdog = _Watchdog()
    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    armed = _watchdog.arm(limit + HANG_GRACE, hung)
    try:
        return component.do_step(start, length)
    except (TimeoutError, ComponentError) as error:
        if expired:
            raise ComponentError(component.name, "doStep", start,
                                 f"no answer within the per-step limit of {limit!r} s", None,
                                 component.log_messages()) from None
        raise error
    finally:
        _watchdog.disarm(armed)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
