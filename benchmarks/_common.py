"""Shared helpers of the benchmark scripts (not tests: they print measured ratios)."""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path


def machine() -> str:
    """One line naming the machine the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def load_tbb() -> Path | None:
    """``libtbb.so.12`` from the tbb wheel of the test extra, loaded globally into this process so
    that ecospy finds it (ecospy's binaries carry no path to it); None where the wheel is absent."""
    import ctypes
    import sysconfig

    library = Path(sysconfig.get_paths()["data"]) / "lib" / "libtbb.so.12"
    if not library.exists():
        return None
    ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    return library


def best_of(function, repeats: int = 5) -> float:
    """Smallest wall time of ``repeats`` calls [s] (the least disturbed by other load)."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def stepping_time(system, compiled: bool = True) -> float:
    """Wall time [s] of stepping ``system`` from start to stop alone (after initialization,
    before freeing), with the compiled pass or the Python pass."""
    from cosim.engine.master import Master

    master = Master(system, compiled=compiled)
    master.initialize()
    started = time.perf_counter()
    master.run_until(master.stop)
    elapsed = time.perf_counter() - started
    master.close()
    return elapsed
