"""Physically invalid states in a result, as warnings with times and values (never silent)."""

from __future__ import annotations

import numpy as np

from cosim.result import SimulationResult

__all__ = ["physical_warnings", "invalid_durations", "CHECK_NAMES", "PhysicalWatch"]

# (flag column, what it means, columns whose values the message shows). The spring's flag says it
# bottomed out during the step that ends at the sample, whose own deflection may be back to
# nothing: its message shows the stance's peak force instead, which the plant finds exactly
# inside steps.
_CHECKS = (
    ("plant.spring_bottomed", "the leg spring bottomed out (compression reached its rest length)",
     ("plant.stance_peak_force",)),
    ("plant.actuator_out_of_travel", "the actuator went out of travel",
     ("plant.actuator_length", "plant.motor_angle")),
    ("plant.body_below_ground", "the body went below the ground surface",
     ("plant.body_height", "ground.ground_height")),
)


# Short names of the checks, as columns of a sweep's table (``spring_bottomed_s``, ...).
CHECK_NAMES = tuple(flag.split(".", 1)[1] for flag, _, _ in _CHECKS)


def _episodes(result: SimulationResult, flag: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The flag as booleans, the sample indices where each episode starts, and the time spent
    flagged [s]."""
    on = result[flag] > 0.5
    starts = np.flatnonzero(on & ~np.concatenate(([False], on[:-1])))
    duration = float(np.sum(np.diff(result.time)[on[:-1]])) if len(result.time) > 1 else 0.0
    return on, starts, duration


def invalid_durations(result: SimulationResult) -> dict[str, float]:
    """Seconds spent in each physically invalid state, by :data:`CHECK_NAMES` (0 when never;
    NaN when the result lacks the flag column).

    A one-sample episode counts as its sample interval, so a nonzero value always means the
    flag was raised.
    """
    durations = {}
    for (flag, _, _), name in zip(_CHECKS, CHECK_NAMES):
        if flag not in result.columns:
            durations[name] = float("nan")
            continue
        _, starts, duration = _episodes(result, flag)
        if len(starts):
            interval = float(np.min(np.diff(result.time))) if len(result.time) > 1 else 0.0
            duration = max(duration, interval)
        durations[name] = duration
    return durations


def physical_warnings(result: SimulationResult) -> list[str]:
    """One message per kind of invalid state: when it first happened, its values, how often.

    Parameters
    ----------
    result : SimulationResult
        Any run with the plant's flag columns; missing columns are skipped.
    """
    # The whole result as one block of the columns the checks read (PhysicalWatch's messages).
    names = ["time", *dict.fromkeys(name for flag, _, shown in _CHECKS for name in (flag, *shown) if name in result.columns)]
    watch = PhysicalWatch(names)
    if len(result.time):
        watch.feed(np.column_stack([np.asarray(result[name], dtype=float) for name in names]))
    return watch.warnings()


class PhysicalWatch:
    """The physical checks of a run, fed its rows in blocks as they are made (a run whose samples
    are not kept) or in one (:func:`physical_warnings`): the same messages either way (the same
    first values, episodes and durations, the durations summed over the same steps in the same
    order).

    Parameters
    ----------
    names : list of str
        The rows' columns: ``time``, then the result's.
    """

    def __init__(self, names: list[str]) -> None:
        position = {name: j for j, name in enumerate(names)}
        self._position = position
        self._checks = [(flag, meaning, shown) for flag, meaning, shown in _CHECKS if flag in position]
        self._episodes = {flag: 0 for flag, _, _ in self._checks}
        self._first: dict[str, tuple[float, list[tuple[str, float]]]] = {}
        self._steps: dict[str, list[np.ndarray]] = {flag: [] for flag, _, _ in self._checks}
        self._previous: tuple[float, dict[str, bool]] | None = None  # the last row's time and flags

    def feed(self, block: np.ndarray) -> None:
        """The next rows (rows × columns, in ``names`` order)."""
        if not len(block):
            return
        time = block[:, 0]
        for flag, _, shown in self._checks:
            on = block[:, self._position[flag]] > 0.5
            before = self._previous[1][flag] if self._previous is not None else False
            starts = np.flatnonzero(on & ~np.concatenate(([before], on[:-1])))
            self._episodes[flag] += len(starts)
            if len(starts) and flag not in self._first:
                row = block[int(starts[0])]
                self._first[flag] = (float(row[0]), [(name, float(row[self._position[name]])) for name in shown
                                                     if name in self._position])
            if self._previous is not None and before:  # the step from the last row before to this block's first
                self._steps[flag].append(np.array([time[0] - self._previous[0]]))
            self._steps[flag].append(np.diff(time)[on[:-1]])
        self._previous = (float(time[-1]), {flag: bool(block[-1, self._position[flag]] > 0.5) for flag, _, _ in self._checks})

    def warnings(self) -> list[str]:
        """The messages of :func:`physical_warnings` for every row fed."""
        messages = []
        for flag, meaning, _ in self._checks:
            if not self._episodes[flag]:
                continue
            first_time, values = self._first[flag]
            shown = ", ".join(f"{name} = {value:.6g}" for name, value in values)
            steps = np.concatenate(self._steps[flag]) if self._steps[flag] else np.zeros(0)
            duration = float(np.sum(steps))
            when = "in the step ending at" if flag == "plant.spring_bottomed" else "at"
            messages.append(f"{meaning} {when} t = {first_time:.6g} s ({shown}); {self._episodes[flag]} episode(s), "
                            f"{duration:.4g} s in all")
        return messages
