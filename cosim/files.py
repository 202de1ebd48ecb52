"""Result files written whole or not at all: CSV tables and figures, through
:mod:`toolchain.atomic` (a temporary file in the same folder, then a rename), so an interrupted
write never leaves a truncated file under the final name. ``write_atomically`` and
``replace_atomically`` are that module's, named here for the layers above."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np

from toolchain.atomic import replace_atomically, write_atomically

__all__ = ["write_atomically", "write_csv_atomically", "figure_png", "save_figure", "replace_atomically", "numeric_csv_rows",
           "csv_names_line", "INCOMPLETE_COMMENT"]

INCOMPLETE_COMMENT = "# INCOMPLETE: the run stopped early; rows end at the last good sample"
"""The first line of the CSV of a run that did not complete; every reader of ours refuses it."""


def figure_png(figure) -> bytes:
    """Lay out a finished matplotlib figure, render it as PNG and close it; returns the bytes."""
    import matplotlib.pyplot as plt

    try:
        figure.tight_layout()
        buffer = io.BytesIO()
        figure.savefig(buffer, dpi=110, format="png")
        return buffer.getvalue()
    finally:
        plt.close(figure)


def save_figure(figure, path: str | os.PathLike) -> Path:
    """Lay out a finished matplotlib figure, save it as PNG atomically (see
    :func:`write_atomically`) and close it; returns the path written."""
    return write_atomically(path, figure_png(figure))


def _by_python(values: np.ndarray) -> np.ndarray:
    """Where a cell is written by Python's ``repr``, not orjson: non-finite values, and
    non-integral ones below 1e-4 in magnitude (orjson writes ``0.00001`` and ``1.5e-7`` where
    repr writes ``1e-05`` and ``1.5e-07``), and integral ones too large to be written as
    integers (above 2^53)."""
    magnitude = np.abs(values)
    with np.errstate(invalid="ignore"):
        whole = values == np.trunc(values)
        return ~np.isfinite(values) | ((magnitude < 1e-4) & ~whole) | (whole & (magnitude > 2**53))


def numeric_csv_rows(columns: list[np.ndarray]) -> bytes:
    """The CSV rows of equal-length float columns, each cell a number as its shortest
    round-trip ``repr``, an integral one (up to 2^53) as an integer (``3``, not ``3.0``).

    orjson writes the whole table row by row at once, with ``repr``'s digits (shortest round
    trip, the nearest of the shortest) at some 30 times the speed; Python's layout is then kept
    by one vectorized pass over the bytes (a ``.0`` ending a cell is an integral value below
    1e16: dropped; ``],[`` between rows: a line break) and by writing the cells
    :func:`_by_python` marks with ``repr``, where orjson wrote ``null`` for them. Tests compare
    the cells with ``repr`` on 900,000 values and on a table row by row.
    """
    import orjson

    values = np.column_stack(columns).astype(np.float64, copy=False)
    marked = _by_python(values)
    table = np.where(marked | (values == 0.0), np.where(marked, np.nan, 0.0), values)  # -0.0 is the integer 0
    text = np.frombuffer(orjson.dumps(table, option=orjson.OPT_SERIALIZE_NUMPY), np.uint8)
    text = text[2:-1].copy()  # "[[a,b],[c,d]]" -> "a,b],[c,d]", writable
    # One pass over the bytes, vectorized: drop the ".0" ending a cell, and turn each "],["
    # between rows into a line break; the final "]" too.
    dot, zero, comma, close, bracket = (np.uint8(ord(c)) for c in ".0,][")
    ends = (text[2:] == comma) | (text[2:] == close)
    integral = np.flatnonzero((text[:-2] == dot) & (text[1:-1] == zero) & ends)
    between = np.flatnonzero((text[:-2] == close) & (text[1:-1] == comma) & (text[2:] == bracket))
    keep = np.ones(len(text), dtype=bool)
    keep[integral] = keep[integral + 1] = False
    keep[between + 1] = keep[between + 2] = False
    text[between] = np.uint8(ord("\n"))
    text[-1] = np.uint8(ord("\n"))
    rows = text[keep].tobytes()
    if marked.any():
        pieces = rows.split(b"null")
        written = [repr(v).encode() for v in values[marked].tolist()]
        pieces[1:] = [w + p for w, p in zip(written, pieces[1:])]
        rows = b"".join(pieces)
    return rows


def _column_cells(column: np.ndarray) -> list[bytes]:
    """A column's cells as UTF-8 bytes, as :func:`numeric_csv_rows` writes them (numbers) or
    quoted by :func:`_quote` (text): for tables with text columns."""
    if column.dtype.kind in "OUS":
        return [_quote(v).encode() for v in column.tolist()]
    return numeric_csv_rows([column]).split(b"\n")[:-1]


def _quote(text: str) -> str:
    # RFC 4180: quoted when it holds a comma, a quote or a line break; quotes doubled.
    text = str(text)
    if any(c in text for c in ',"\r\n') or text != text.strip():
        return '"' + text.replace('"', '""') + '"'
    return text


def csv_names_line(names: list[str]) -> bytes:
    """The header row of a CSV table, each name quoted where CSV needs it (``matrix[1,2]``)."""
    return ",".join(_quote(name) for name in names).encode() + b"\n"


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

    rows = b""
    if arrays and len(arrays[0]):
        if any(a.dtype.kind in "OUS" for a in arrays):  # text (String outputs, Binary as hex): cell by cell
            cells = [_column_cells(a) for a in arrays]
            rows = b"\n".join(map(b",".join, zip(*cells))) + b"\n"
        else:  # numbers only: the whole table at once, no call per value
            rows = numeric_csv_rows(arrays)

    def write(stream: BinaryIO) -> None:
        if comment:
            stream.write(comment.encode() + b"\n")
        stream.write(csv_names_line(names))
        if rows:
            stream.write(rows)

    return replace_atomically(path, write)


def write_rows_atomically(path: str | os.PathLike, rows: list[dict]) -> Path:
    """A study's rows as a tidy CSV, one row per dict, the first row's keys as the header, floats
    by ``repr`` (the shortest text that reads back the same), written atomically."""
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else [], lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return write_atomically(path, buffer.getvalue())
