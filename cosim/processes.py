"""Child processes that may die or outlive their parent: how one ended, and a watch on the parent.

Used by sweep workers (:mod:`cosim.studies.workers`) and by the hosts of isolated components
(:mod:`cosim.fmi.isolation`).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable

__all__ = ["ORPHAN_CHECK_PERIOD", "SPIN", "how_it_ended", "watch_parent", "leave_orphaned", "wait_briefly"]

ORPHAN_CHECK_PERIOD = 1.0  # [s] how often a child asks whether its parent still runs

# [s] how long a process polls a connection before it sleeps in a blocking read. Waking a
# sleeping process costs about 40 us on a 2-core virtual machine, each way; a request and its
# answer then take 80 us, against 28 us when both sides poll (benchmarks/bench_isolation.py).
SPIN = 2e-4


def how_it_ended(exitcode: int | None) -> str:
    """How a process ended, from its exit code (negative: the signal that ended it), as
    ``SIGSEGV``, ``signal 70`` or ``exit code 3``."""
    if exitcode is None:
        return "unknown"
    if exitcode < 0:
        try:
            return signal.Signals(-exitcode).name
        except ValueError:
            return f"signal {-exitcode}"
    return f"exit code {exitcode}"


def wait_briefly(connection, spin: float = SPIN) -> None:
    """Poll ``connection`` for up to ``spin`` seconds (it returns as soon as there is data);
    the blocking read that follows then often finds the answer already there."""
    if connection.poll(0):
        return
    until = time.perf_counter() + spin
    while time.perf_counter() < until:
        if connection.poll(0):
            return


def watch_parent(parent: int, on_orphaned: Callable[[], None], period: float = ORPHAN_CHECK_PERIOD) -> threading.Thread:
    """A daemon thread that calls ``on_orphaned`` once the process ``parent`` is no longer this
    process's parent (it died and this one was adopted). ``on_orphaned`` should end the process.

    It runs while the main thread is inside an FMU's C code (ctypes releases the GIL there) or
    in a long Python loop, so a busy child notices too.
    """
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period)
        on_orphaned()

    thread = threading.Thread(target=watch, name="watch-parent", daemon=True)
    thread.start()
    return thread


def leave_orphaned() -> None:
    """End this process at once, removing its scratch folders (its parent is gone)."""
    from cosim.scratch import remove_own_folders

    remove_own_folders()
    os._exit(1)
