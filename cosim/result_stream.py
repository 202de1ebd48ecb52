"""A run's samples written to its result file in blocks as they are made, so that a long run's
memory stays flat however long it runs.

Two formats stream: CSV and ``.npz``, each file byte for byte what
:meth:`cosim.result.SimulationResult.save` writes for the same samples (tested), so that a run
gives the same file streamed or whole.

- **CSV**: the rows go, as they come, to ``NAME.incomplete.csv``, which starts with the line
  ``# INCOMPLETE`` that every reader refuses. A run that completes writes ``NAME.csv`` from it
  (the names, then the rows copied without that line) through a temporary file and a rename,
  then removes it; a run that fails, is interrupted or is killed leaves it, marked, as a failed
  run always did.
- **.npz**: one raw file per column in a scratch folder (removed with the process, or by the
  next one after a kill); at the end the archive is written from them, a column at a time, as
  ``NAME.npz`` or, for a run that stopped early, ``NAME.incomplete.npz`` with
  ``__complete__ = False``.

``.mat`` files, and runs with String or Binary outputs, are written whole at the end
(:func:`streams`).

An output interval keeps every ``every``-th sample from the start, and the last one.
"""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import numpy as np

from cosim.files import INCOMPLETE_COMMENT, csv_names_line, numeric_csv_rows
from cosim.scratch import scratch_folder
from toolchain.atomic import replace_atomically

__all__ = ["ResultStream", "CsvStream", "NpzStream", "STREAMED_FORMATS", "open_stream", "incomplete_name"]

_CHUNK = 1 << 20  # bytes copied at a time when a file is made from another


def incomplete_name(path: Path) -> Path:
    """``NAME.incomplete.EXT`` beside ``NAME.EXT``: where the samples of a run that stopped early go."""
    return path.with_name(path.stem + ".incomplete" + path.suffix)


class ResultStream:
    """Rows of ``time`` then every column, written as they come (see the module).

    Parameters
    ----------
    path : Path
        The result file of a complete run.
    names : list of str
        ``time`` and the column names, in order.
    every : int
        Keep every ``every``-th sample (counted from the start) and the last one.

    Attributes
    ----------
    rows : int
        Samples written so far.
    last_time : float or None
        Time of the newest sample given [s] (None before the first).
    """

    def __init__(self, path: Path, names: list[str], every: int = 1) -> None:
        self.path, self.names, self.every = Path(path), list(names), every
        self.rows = 0
        self.last_time: float | None = None
        self._seen = 0  # samples given, written or not
        self._last: np.ndarray | None = None  # the newest sample given, if it was not written

    def write(self, block: np.ndarray) -> None:
        """Take the next samples (rows × columns, float64)."""
        if not len(block):
            return
        keep = block if self.every == 1 else block[(-self._seen) % self.every::self.every]
        self._seen += len(block)
        self.last_time = float(block[-1, 0])
        self._last = None if (self._seen - 1) % self.every == 0 else block[-1].copy()
        if len(keep):
            self._write_rows(np.ascontiguousarray(keep))
            self.rows += len(keep)

    def finish(self, complete: bool, warnings: list[str] | None = None) -> Path:
        """End the file: the whole result under :attr:`path` when ``complete``, else the samples
        so far under :func:`incomplete_name`; returns the path written."""
        if self._last is not None:  # the last sample, off the interval's grid
            self._write_rows(self._last[None, :])
            self.rows += 1
            self._last = None
        return self._finish(complete, list(warnings or []))

    def _write_rows(self, rows: np.ndarray) -> None:
        raise NotImplementedError

    def _finish(self, complete: bool, warnings: list[str]) -> Path:
        raise NotImplementedError


class CsvStream(ResultStream):
    """A CSV result, streamed into ``NAME.incomplete.csv`` (see the module)."""

    def __init__(self, path: Path, names: list[str], every: int = 1) -> None:
        super().__init__(path, names, every)
        self.incomplete = incomplete_name(self.path)
        self.incomplete.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.incomplete, "wb")  # open for the run's length; closed in finish
        self._stream.write(INCOMPLETE_COMMENT.encode() + b"\n" + csv_names_line(self.names))

    def _write_rows(self, rows: np.ndarray) -> None:
        self._stream.write(numeric_csv_rows([rows[:, j] for j in range(rows.shape[1])]))

    def _finish(self, complete: bool, warnings: list[str]) -> Path:
        self._stream.close()
        if not complete:
            return self.incomplete

        def write(stream) -> None:
            with open(self.incomplete, "rb") as source:
                source.readline()  # the INCOMPLETE line
                shutil.copyfileobj(source, stream, _CHUNK)

        replace_atomically(self.path, write)
        self.incomplete.unlink()
        return self.path


class NpzStream(ResultStream):
    """A ``.npz`` result: raw columns in a scratch folder, the archive at the end (see the module)."""

    def __init__(self, path: Path, names: list[str], every: int = 1) -> None:
        super().__init__(path, names, every)
        self._folder = scratch_folder("stream")
        self._files = [open(self._folder / f"{j}.raw", "wb") for j in range(len(self.names))]

    def _write_rows(self, rows: np.ndarray) -> None:
        for j, stream in enumerate(self._files):
            stream.write(np.ascontiguousarray(rows[:, j], dtype="<f8").tobytes())

    def _finish(self, complete: bool, warnings: list[str]) -> Path:
        for stream in self._files:
            stream.close()
        target = self.path if complete else incomplete_name(self.path)
        try:
            replace_atomically(target, lambda stream: self._archive(stream, complete, warnings))
        finally:
            shutil.rmtree(self._folder, ignore_errors=True)
        return target

    def _archive(self, stream, complete: bool, warnings: list[str]) -> None:
        """The archive ``numpy.savez`` writes for these columns (entry by entry, the same bytes),
        each column copied from its raw file."""
        fmt = np.lib.format
        # A zero-stride stand-in of the column's shape: its header, no memory.
        shape = np.lib.stride_tricks.as_strided(np.zeros(1), shape=(self.rows,), strides=(0,))
        with zipfile.ZipFile(stream, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as archive:
            for j, name in enumerate(self.names):
                with archive.open(name + ".npy", "w", force_zip64=True) as entry:
                    fmt.write_array_header_1_0(entry, fmt.header_data_from_array_1_0(shape))
                    with open(self._folder / f"{j}.raw", "rb") as raw:
                        shutil.copyfileobj(raw, entry, _CHUNK)
            extras = {"__complete__": np.array(complete)}
            if warnings:
                extras["__warnings__"] = np.array(warnings, dtype=str)
            for name, value in extras.items():
                with archive.open(name + ".npy", "w", force_zip64=True) as entry:
                    fmt.write_array(entry, value)


_STREAMS = {".csv": CsvStream, ".npz": NpzStream}
STREAMED_FORMATS = tuple(_STREAMS)
"""The result formats written as the run goes."""


def open_stream(path: str | os.PathLike, names: list[str], every: int = 1) -> ResultStream:
    """The stream of the format ``path``'s extension names (one of :data:`STREAMED_FORMATS`)."""
    path = Path(path)
    return _STREAMS[path.suffix.lower()](path, names, every)
