"""The result table of a run: one row per communication point, grown in blocks, or handed in
blocks to a stream that writes them (:mod:`cosim.result_stream`), so that memory stays flat."""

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
    sink : callable, optional
        Given each full block of rows (an array, rows × (1 + columns)) and, at :meth:`flush`, the
        rest: the table then holds one block at most, and :meth:`result` no rows.
    block : int
        Rows per block handed to ``sink``.

    Attributes
    ----------
    filled : int
        Rows in the table.
    flushed : int
        Rows handed to the sink.
    """

    def __init__(self, columns: list[str], capacity: int, sink=None, block: int = 4096) -> None:
        self.columns = columns
        self.capacity = capacity
        self.sink = sink
        self.table = np.empty((min(capacity, block if sink is not None else 4096), 1 + len(columns)))
        self.filled = 0
        self.flushed = 0
        self._last: np.ndarray | None = None  # the newest row handed to the sink

    @property
    def rows(self) -> int:
        """Rows recorded so far, handed on or not."""
        return self.flushed + self.filled

    def flush(self) -> None:
        """Hand the rows in the table to the sink (nothing without one)."""
        if self.sink is None or not self.filled:
            return
        self.sink(self.table[:self.filled])
        self._last = self.table[self.filled - 1].copy()
        self.flushed += self.filled
        self.filled = 0

    def reserve(self, count: int) -> np.ndarray:
        """Room for ``count`` more rows, as a view to fill (the caller then :meth:`commit` s the
        rows it filled)."""
        if self.sink is not None and self.filled + count > len(self.table):
            self.flush()
        needed = self.filled + count
        if needed > len(self.table):
            limit = self.capacity - self.flushed
            grown = np.empty((min(max(needed, 2 * len(self.table)), limit), self.table.shape[1]))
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
        return self.table[self.filled - 1] if self.filled else self._last

    def result(self, complete: bool, metadata: dict) -> SimulationResult:
        """The rows so far as a :class:`SimulationResult` (a copy); with a sink, the rows go to it
        and the result has none."""
        if self.sink is not None:
            self.flush()
            return SimulationResult(np.zeros(0), {name: np.zeros(0) for name in self.columns}, [], complete, metadata)
        if not self.filled:
            return SimulationResult(np.zeros(0), {}, [], False, {})
        data = self.table[:self.filled].copy()
        columns = {name: data[:, i + 1] for i, name in enumerate(self.columns)}
        return SimulationResult(data[:, 0], columns, [], complete, metadata)
