"""A co-simulation against the monolithic reference: the one comparison every study uses.

Errors are taken on the co-simulation's grid, with the reference interpolated linearly onto
it (its rows are 0.5 ms apart plus one at every event, so the interpolation error is far below
the coupling errors measured).
"""

from __future__ import annotations

import math

import numpy as np

from cosim.analysis.metrics import RunMetrics
from cosim.result import SimulationResult

__all__ = ["trajectory_errors", "event_errors"]


def trajectory_errors(cosim: SimulationResult, reference: SimulationResult) -> dict:
    """Max and RMS CoM error [mm] and RMS toe-force error [N] of ``cosim`` against ``reference``."""
    t = cosim.time
    dy = cosim["plant.body_height"] - np.interp(t, reference.time, reference["plant.body_height"])
    df = cosim["plant.spring_force"] - np.interp(t, reference.time, reference["plant.spring_force"])
    duration = t[-1] - t[0]
    return {
        "max_body_error_mm": 1e3 * float(np.abs(dy).max()),
        "rms_body_error_mm": 1e3 * float(np.sqrt(np.trapezoid(dy**2, t) / duration)),
        "rms_force_error_N": float(np.sqrt(np.trapezoid(df**2, t) / duration)),
    }


def event_errors(cosim: RunMetrics, reference: RunMetrics) -> dict:
    """Worst differences hop by hop: touchdown and liftoff times [ms], peak toe force [N], and
    the two hop counts (hops are paired in order; the shorter list ends the pairing)."""
    pairs = list(zip(cosim.hops, reference.hops))
    touchdown = [abs(a.touchdown_time - b.touchdown_time) for a, b in pairs]
    liftoff = [abs(a.liftoff_time - b.liftoff_time) for a, b in pairs
               if math.isfinite(a.liftoff_time) and math.isfinite(b.liftoff_time)]
    peaks = [abs(a.peak_force - b.peak_force) for a, b in pairs]
    return {
        "max_touchdown_time_error_ms": 1e3 * max(touchdown) if touchdown else float("nan"),
        "max_liftoff_time_error_ms": 1e3 * max(liftoff) if liftoff else float("nan"),
        "max_peak_force_error_N": max(peaks) if peaks else float("nan"),
        "hop_count": [len(cosim.hops), len(reference.hops)],
    }
