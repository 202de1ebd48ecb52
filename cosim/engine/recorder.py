"""The result table of a run: one row per communication point, grown in blocks."""

from __future__ import annotations

import numpy as np

from cosim.result import SimulationResult

__all__ = ["Recorder"]


class Recorder:
    """Rows of ``time`` then every recorded output, in column order.

    Parameters
    ----------
    columns : list of str
        ``instance.variable`` of every recorded output.
    capacity : int
        The most rows the run can have (steps + 1); the table never grows past it.
    """

    def __init__(self, columns: list[str], capacity: int) -> None:
        self.columns = columns
        self.capacity = capacity
        self.table = np.empty((min(capacity, 4096), 1 + len(columns)))
        self.filled = 0

    def reserve(self, count: int) -> np.ndarray:
        """Room for ``count`` more rows, as a view to fill (the caller then :meth:`commit` s the
        rows it filled)."""
        needed = self.filled + count
        if needed > len(self.table):
            grown = np.empty((min(max(needed, 2 * len(self.table)), self.capacity), self.table.shape[1]))
            grown[:self.filled] = self.table[:self.filled]
            self.table = grown
        return self.table[self.filled:needed]

    def commit(self, count: int) -> None:
        """The first ``count`` rows of the last :meth:`reserve` are filled: they are the table's now."""
        self.filled += count

    def record(self, row: list) -> None:
        """Append one row."""
        self.reserve(1)[0] = row
        self.filled += 1

    def last_row(self) -> np.ndarray:
        """The newest row."""
        return self.table[self.filled - 1]

    def result(self, complete: bool, metadata: dict) -> SimulationResult:
        """The rows so far as a :class:`SimulationResult` (a copy)."""
        if not self.filled:
            return SimulationResult(np.zeros(0), {}, [], False, {})
        data = self.table[:self.filled].copy()
        columns = {name: data[:, i + 1] for i, name in enumerate(self.columns)}
        return SimulationResult(data[:, 0], columns, [], complete, metadata)
