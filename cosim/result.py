"""A simulation result: sampled columns, the events seen, written as CSV, ``.npz`` or ``.mat``."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.files import INCOMPLETE_COMMENT, write_atomically, write_csv_atomically

__all__ = ["load_result", "ResultEvent", "SimulationResult", "RESULT_FORMATS", "matlab_field"]

# The file formats a result is written in, by the output's extension.
RESULT_FORMATS = (".csv", ".npz", ".mat")


def matlab_field(name: str) -> str:
    """A variable name as a MATLAB struct field: ``vector_out[1,2]`` becomes ``vector_out_1_2``
    (letters, digits and underscores, starting with a letter, at most 63 characters)."""
    import re

    field = re.sub(r"\W+", "_", name).strip("_") or "x"
    if not field[0].isalpha():
        field = "v_" + field
    return field[:63]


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

    def every(self, k: int) -> SimulationResult:
        """Every ``k``-th sample from the first, and the last one (an output interval of k steps)."""
        keep = np.arange(0, len(self.time), k)
        if len(self.time) and keep[-1] != len(self.time) - 1:
            keep = np.append(keep, len(self.time) - 1)
        return SimulationResult(self.time[keep], {name: column[keep] for name, column in self.columns.items()},
                                list(self.events), self.complete, dict(self.metadata))

    def event_times(self, kind: str) -> list[float]:
        """Times of the events of one kind [s]."""
        return [e.time for e in self.events if e.kind == kind]

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write ``time`` then every column, atomically (see :func:`write_csv_atomically`)."""
        names = ["time", *self.columns]
        data = [self.time, *self.columns.values()]
        header = None if self.complete else INCOMPLETE_COMMENT
        return write_csv_atomically(path, names, data, header)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the result in the format its extension names (see :data:`RESULT_FORMATS`):
        ``.csv`` (:meth:`to_csv`), ``.npz`` (:meth:`to_npz`), ``.mat`` (:meth:`to_mat`).

        Raises
        ------
        ValueError
            For another extension.
        """
        suffix = Path(path).suffix.lower()
        if suffix not in _FORMATS:
            raise ValueError(f"{path}: results are written as {', '.join(RESULT_FORMATS)}, not {suffix or 'no extension'!r}")
        return getattr(self, _FORMATS[suffix][0])(path)

    def _arrays(self) -> dict[str, np.ndarray]:
        """``time`` then every column, text columns as unicode arrays (no pickles needed)."""
        arrays = {"time": np.asarray(self.time, dtype=float)}
        for name, column in self.columns.items():
            column = np.asarray(column)
            arrays[name] = column.astype(str) if column.dtype.kind == "O" else column
        return arrays

    def to_structured(self) -> np.ndarray:
        """The result as a NumPy structured array: a field ``time`` and one per column, named
        as in the CSV, one record per sample (the shape ``fmpy.simulate_fmu`` returns).

        Examples
        --------
        >>> result = SimulationResult(np.array([0.0, 0.5]), {"a.y": np.array([1.0, 2.0])})
        >>> result.to_structured()["a.y"]
        array([1., 2.])
        """
        arrays = self._arrays()
        table = np.empty(len(self.time), dtype=[(name, array.dtype) for name, array in arrays.items()])
        for name, array in arrays.items():
            table[name] = array
        return table

    def to_dataframe(self):
        """The result as a pandas DataFrame, columns ``time`` and then as in the CSV.

        Raises
        ------
        ImportError
            Where pandas is not installed (``pip install pandas``; hopper-cosim does not need it).
        """
        try:
            import pandas
        except ImportError as error:
            raise ImportError("SimulationResult.to_dataframe needs pandas (pip install pandas); to_structured() needs "
                              "nothing more") from error
        return pandas.DataFrame(self._arrays())

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write a numpy ``.npz`` archive atomically: one array per column, named as in the CSV
        (``time``, ``plant.body_height``, ...), plus ``__complete__`` (False for a run that
        stopped early) and, when the run warned, ``__warnings__`` (the texts). ``numpy.load(path)`` gives back exactly the values recorded."""
        import io

        buffer = io.BytesIO()
        warned = {"__warnings__": np.array(self.metadata["warnings"], dtype=str)} if self.metadata.get("warnings") else {}
        np.savez(buffer, **self._arrays(), __complete__=np.array(self.complete), **warned)
        return write_atomically(path, buffer.getvalue())

    def to_mat(self, path: str | os.PathLike) -> Path:
        """Write a MATLAB ``.mat`` file (version 5, scipy.io) atomically.

        ``time``; one struct per instance whose fields are its columns (``plant.body_height``
        is ``result.plant.body_height``, an array element ``m.v[1,2]`` the field ``v_1_2``);
        ``columns`` and ``fields``, the CSV column names and where each went; ``complete``;
        ``warnings`` when the run warned.
        ``scipy.io.loadmat`` gives back exactly the values recorded (doubles stay doubles).
        """
        import io

        from scipy.io import savemat

        arrays = self._arrays()
        content: dict = {"time": arrays.pop("time"), "complete": self.complete}
        placed = []
        for name, column in arrays.items():
            if column.dtype.kind == "U":
                column = column.astype(object)  # a cell array of strings, not a blank-padded char matrix
            instance, _, variable = name.partition(".")
            struct = content.setdefault(matlab_field(instance), {})
            field = matlab_field(variable)
            while field in struct:  # two names that differ only in punctuation
                field = field[:60] + "_x"
            struct[field] = column
            placed.append(f"{matlab_field(instance)}.{field}")
        content["columns"] = np.array(list(arrays), dtype=object)
        content["fields"] = np.array(placed, dtype=object)
        if self.metadata.get("warnings"):
            content["warnings"] = np.array(list(self.metadata["warnings"]), dtype=object)
        buffer = io.BytesIO()
        savemat(buffer, content, do_compression=True)
        return write_atomically(path, buffer.getvalue())


def _incomplete(path: Path) -> ValueError:
    return ValueError(f"{path}: marked incomplete (a run that stopped early); replay a complete result")


def _read_csv(path: Path) -> SimulationResult:
    """A CSV result, ours or another tool's with a ``time`` column first (text columns left out)."""
    import csv

    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    if rows and rows[0] and rows[0][0].startswith("#"):
        raise _incomplete(path)
    if not rows or not rows[0] or rows[0][0].strip() != "time":
        raise ValueError(f"{path}: the first column must be 'time'")
    names, body = [name.strip() for name in rows[0]], rows[1:]
    columns = {}
    for position, name in enumerate(names):
        try:
            columns[name] = np.array([float(row[position]) for row in body])
        except (ValueError, IndexError):
            if position == 0:
                raise ValueError(f"{path}: the time column holds a cell that is not a number") from None
            continue  # a text column: not a signal
    time = columns.pop("time")
    return SimulationResult(time, columns, [], True, {})


def _read_npz(path: Path) -> SimulationResult:
    """A ``.npz`` result as :meth:`SimulationResult.to_npz` writes it (numeric arrays only)."""
    with np.load(path, allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    if "__complete__" in arrays and not bool(arrays.pop("__complete__")):
        raise _incomplete(path)
    if "time" not in arrays:
        raise ValueError(f"{path}: no 'time' array")
    time = np.asarray(arrays.pop("time"), dtype=float)
    warned = {"warnings": [str(w) for w in arrays.pop("__warnings__")]} if "__warnings__" in arrays else {}
    return SimulationResult(time, {k: np.asarray(v, dtype=float) for k, v in arrays.items() if v.dtype.kind in "fiub"},
                            [], True, warned)


def _read_mat(path: Path) -> SimulationResult:
    """A ``.mat`` result as :meth:`SimulationResult.to_mat` writes it (numeric fields only)."""
    from scipy.io import loadmat

    content = loadmat(path, simplify_cells=True)
    if "complete" in content and not bool(content["complete"]):
        raise _incomplete(path)
    if "time" not in content or "columns" not in content:
        raise ValueError(f"{path}: not a result of hopper-cosim (no 'time' and 'columns')")
    columns = {}
    for name, placed in zip(np.atleast_1d(content["columns"]), np.atleast_1d(content["fields"])):
        instance, _, variable = str(placed).partition(".")
        value = np.asarray(content[instance][variable])
        if value.dtype.kind in "fiub":
            columns[str(name)] = value.astype(float).ravel()
    warned = {"warnings": [str(w) for w in np.atleast_1d(content["warnings"])]} if "warnings" in content else {}
    return SimulationResult(np.asarray(content["time"], dtype=float).ravel(), columns, [], True, warned)


# The formats of a result, by extension: the method of SimulationResult that writes one and the
# function that reads it back. One table, so that a format added here is written by save(), read
# by load_result() and named in every message and check (RESULT_FORMATS).
_FORMATS = {".csv": ("to_csv", _read_csv), ".npz": ("to_npz", _read_npz), ".mat": ("to_mat", _read_mat)}
RESULT_FORMATS = tuple(_FORMATS)
"""The extensions a result is written in and read from."""


def load_result(path: str | os.PathLike) -> SimulationResult:
    """A result file as :meth:`SimulationResult.save` writes it (``.csv``, ``.npz``, ``.mat``),
    or a CSV of another tool's with a ``time`` column first; numeric columns only.

    Raises
    ------
    ValueError
        For an unreadable or unknown format, a file marked incomplete, no ``time`` column, or
        cells that are not numbers.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    if suffix not in _FORMATS:
        raise ValueError(f"{path}: a recorded signal is read from {', '.join(RESULT_FORMATS)}, not {suffix or 'no extension'!r}")
    return _FORMATS[suffix][1](path)
