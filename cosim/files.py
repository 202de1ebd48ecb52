"""Files written whole or not at all: bytes, CSV columns and figures, through a temporary file
in the same folder and a rename, so an interrupted write never leaves a truncated file under
the final name."""

from __future__ import annotations

import io
import os
import uuid
from pathlib import Path
from typing import BinaryIO, Callable

import numpy as np

__all__ = ["write_atomically", "write_csv_atomically", "save_figure", "replace_atomically"]


def replace_atomically(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write`` with a binary stream on a temporary file beside ``path``, then rename it
    to ``path``; on any exception the temporary file is removed and ``path`` is untouched.

    The temporary file is created with ``open(..., "xb")`` rather than ``mkstemp``, so the
    result gets the mode of any new file (0666 less the umask), not mkstemp's 0600.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}-{uuid.uuid4().hex[:12]}.part")
    try:
        with open(temporary, "xb") as stream:
            write(stream)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target


def write_atomically(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` whole or not at all (see :func:`replace_atomically`)."""
    payload = data.encode() if isinstance(data, str) else data
    return replace_atomically(path, lambda stream: stream.write(payload))


def save_figure(figure, path: str | os.PathLike) -> Path:
    """Lay out a finished matplotlib figure, save it as PNG atomically (see
    :func:`write_atomically`) and close it; returns the path written."""
    import matplotlib.pyplot as plt

    try:
        figure.tight_layout()
        buffer = io.BytesIO()
        figure.savefig(buffer, dpi=110, format="png")
        return write_atomically(path, buffer.getvalue())
    finally:
        plt.close(figure)


def _column_cells(column: np.ndarray) -> list[bytes]:
    """A column's cells as UTF-8 bytes: a number as its shortest round-trip ``repr``
    (deterministic: the same run gives the same bytes), an integral one as an integer (``3``,
    not ``3.0``) while a double holds it exactly (up to 2^53); text quoted by :func:`_quote`.

    Numbers are formatted a whole column at a time by orjson, whose digits are ``repr``'s
    (shortest round trip, the nearest of the shortest) at some 30 times the speed. Its layout
    differs from ``repr`` only below 1e-4 in magnitude (``0.00001`` and ``1.5e-7`` where repr
    writes ``1e-05`` and ``1.5e-07``) and for NaN and infinities (``null``): those cells, and
    the integral ones, are written by Python (a test compares both on millions of values).
    """
    if column.dtype.kind in "OUS":
        return [_quote(v).encode() for v in column.tolist()]
    import orjson

    column = np.ascontiguousarray(column, dtype=np.float64)
    if not len(column):
        return []
    # Every cell orjson ends with ".0" is an integral value below 1e16: dropping the ".0" of all
    # of them at once (one C-level replace) writes the integers.
    text = orjson.dumps(column, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1] + b","
    cells = text.replace(b".0,", b",").split(b",")[:-1]
    magnitude = np.abs(column)
    with np.errstate(invalid="ignore"):
        integral = np.isfinite(column) & (column == np.trunc(column)) & (magnitude <= 2**53)
        by_python = ~np.isfinite(column) | ((magnitude < 1e-4) & ~integral) | (~integral & (column == np.trunc(column)))
    for index in np.flatnonzero(by_python).tolist():
        cells[index] = repr(float(column[index])).encode()
    for index in np.flatnonzero(integral & np.signbit(column) & (column == 0.0)).tolist():
        cells[index] = b"0"  # -0.0 is the integer 0
    return cells


def _quote(text: str) -> str:
    # RFC 4180: quoted when it holds a comma, a quote or a line break; quotes doubled.
    text = str(text)
    if any(c in text for c in ',"\r\n') or text != text.strip():
        return '"' + text.replace('"', '""') + '"'
    return text


def write_csv_atomically(
    path: str | os.PathLike, names: list[str], columns: list[np.ndarray], comment: str | None = None
) -> Path:
    """Write columns to a CSV file through a temporary file and a rename.

    An interrupted write never leaves a truncated file under ``path``.

    Parameters
    ----------
    path : path-like
        Destination.
    names : list of str
        Header row.
    columns : list of numpy.ndarray
        Equal-length columns; booleans are written as 0/1.
    comment : str, optional
        A first line, written as is (it should start with ``#``).
    """
    # Text columns (String outputs, FMI 3 Binary as hex) stay text, quoted as CSV requires.
    arrays = [np.asarray(c) if np.asarray(c).dtype.kind in "OUS" else np.asarray(c, dtype=float) for c in columns]
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        raise ValueError(f"columns of unequal length {sorted(lengths)} for {path}")

    cells = [_column_cells(a) for a in arrays]  # whole columns at a time: C-level loops, no call per value

    def write(stream: BinaryIO) -> None:
        if comment:
            stream.write(comment.encode() + b"\n")
        stream.write(",".join(_quote(name) for name in names).encode() + b"\n")  # matrix[1,2] needs quotes
        if cells and len(cells[0]):
            stream.write(b"\n".join(map(b",".join, zip(*cells))) + b"\n")

    return replace_atomically(path, write)
