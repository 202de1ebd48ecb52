"""Physically invalid states in a result, as warnings with times and values (never silent)."""

from __future__ import annotations

import numpy as np

from cosim.result import SimulationResult

__all__ = ["physical_warnings"]

# (flag column, what it means, columns whose values the message shows)
_CHECKS = (
    ("plant.spring_bottomed", "the leg spring bottomed out (compression reached its rest length)",
     ("plant.spring_deflection", "plant.spring_force")),
    ("plant.actuator_out_of_travel", "the actuator went out of travel",
     ("plant.actuator_length", "plant.motor_angle")),
    ("plant.body_below_ground", "the body went below the ground surface",
     ("plant.body_height", "ground.ground_height")),
)


def physical_warnings(result: SimulationResult) -> list[str]:
    """One message per kind of invalid state: when it first happened, its values, how often.

    Parameters
    ----------
    result : SimulationResult
        Any run with the plant's flag columns; missing columns are skipped.
    """
    messages = []
    for flag, meaning, shown in _CHECKS:
        if flag not in result.columns:
            continue
        on = result[flag] > 0.5
        if not on.any():
            continue
        starts = np.flatnonzero(on & ~np.concatenate(([False], on[:-1])))
        first = int(starts[0])
        values = ", ".join(f"{name} = {result[name][first]:.6g}" for name in shown if name in result.columns)
        duration = float(np.sum(np.diff(result.time)[on[:-1]])) if len(result.time) > 1 else 0.0
        messages.append(
            f"{meaning} at t = {result.time[first]:.6g} s ({values}); {len(starts)} episode(s), {duration:.4g} s in all"
        )
    return messages
