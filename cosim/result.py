"""A simulation result: sampled columns, the events seen, written as CSV."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.files import write_csv_atomically

__all__ = ["ResultEvent", "SimulationResult"]


@dataclass(frozen=True)
class ResultEvent:
    """An event reported by a simulation.

    Attributes
    ----------
    kind : str
        ``touchdown``, ``liftoff``, ``apex``, ``peak_force``, ``spring_bottomed``, ...
    time : float
        [s].
    source : str
        Where it came from (for example ``plant`` or ``reference``).
    """

    kind: str
    time: float
    source: str = "plant"


@dataclass
class SimulationResult:
    """Time series of a run, one row per sample, columns named ``instance.variable``.

    Attributes
    ----------
    time : numpy.ndarray
        Sample times [s], non-decreasing.
    columns : dict of str to numpy.ndarray
        One array per variable, aligned with ``time``.
    events : list of ResultEvent
        Events in time order.
    complete : bool
        False when the run stopped before its stop time; such a result is written with
        an ``# INCOMPLETE`` first line so that no reader mistakes it for a whole run.
    metadata : dict
        Free-form facts about the run (scenario, controller, step size ...).
    """

    time: np.ndarray
    columns: dict[str, np.ndarray]
    events: list[ResultEvent] = field(default_factory=list)
    complete: bool = True
    metadata: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r} in the result; columns: {', '.join(self.columns)}") from None

    def event_times(self, kind: str) -> list[float]:
        """Times of the events of one kind [s]."""
        return [e.time for e in self.events if e.kind == kind]

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write ``time`` then every column, atomically (see :func:`write_csv_atomically`)."""
        names = ["time", *self.columns]
        data = [self.time, *self.columns.values()]
        header = None if self.complete else "# INCOMPLETE: the run stopped early; rows end at the last good sample"
        return write_csv_atomically(path, names, data, header)
