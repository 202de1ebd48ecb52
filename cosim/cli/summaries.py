"""Plain-text table of the key numbers of runs, for the terminal."""

from __future__ import annotations

import math

from cosim.analysis.metrics import compute_metrics
from cosim.result import SimulationResult

__all__ = ["format_summary"]


def _fmt(value: float, digits: int) -> str:
    return "-" if not math.isfinite(value) else f"{value:.{digits}f}"


def format_summary(rows: list[tuple[str, object, SimulationResult]]) -> str:
    """One line per run: peak force and stance per hop, apex lags, CoM error, motor work.

    Parameters
    ----------
    rows : list of (label, case, result)
        ``case`` needs ``nominal`` and ``plant`` (a :class:`~cosim.analysis.cases.ReferenceCase`).
    """
    lines = [
        f"{'run':<22} {'peak force per hop [N]':<26} {'stance per hop [s]':<26} {'apex lag [ms]':<18} "
        f"{'max|y-y*| [mm]':>14} {'motor +/- work [J]':>20}"
    ]
    for label, case, result in rows:
        m = compute_metrics(result, case.nominal, case.plant.motor_torque_limit)
        peaks = " ".join(_fmt(h.peak_force, 1) for h in m.hops)
        stances = " ".join(_fmt(h.stance_duration, 4) for h in m.hops)
        lags = " ".join(_fmt(1e3 * h.apex_lag, 2) for h in m.hops if math.isfinite(h.apex_lag))
        work = f"{m.motor_positive_work:.2f}/{m.motor_negative_work:.2f}"
        lines.append(
            f"{label:<22} {peaks:<26} {stances:<26} {lags:<18} {_fmt(m.max_body_error_mm, 2):>14} {work:>20}"
        )
    return "\n".join(lines)
