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


def _column_text(column: np.ndarray) -> list[str]:
    """A column's cells: a number as its shortest round-trip ``repr`` (deterministic: the same
    run gives the same bytes), an integral one as an integer (``3``, not ``3.0``) while a
    double holds it exactly (up to 2^53); text quoted by :func:`_quote`. Built for the whole
    column at once: one Python call per value was most of the writer's time."""
    if column.dtype.kind in "OUS":
        return [_quote(v) for v in column.tolist()]
    text = list(map(repr, column.tolist()))
    with np.errstate(invalid="ignore"):
        integral = np.isfinite(column) & (column == np.trunc(column)) & (np.abs(column) <= 2**53)
    if not integral.any():
        return text
    merged = np.array(text, dtype=object)
    merged[integral] = list(map(str, column[integral].astype(np.int64).tolist()))
    return merged.tolist()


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

    texts = [_column_text(a) for a in arrays]  # whole columns at a time: C-level loops, no call per value

    def write(binary: BinaryIO) -> None:
        stream = io.TextIOWrapper(binary, newline="")
        if comment:
            stream.write(comment + "\n")
        stream.write(",".join(_quote(name) for name in names) + "\n")  # matrix[1,2] needs quotes
        if texts and len(texts[0]):
            stream.write("\n".join(map(",".join, zip(*texts))) + "\n")
        stream.flush()
        stream.detach()  # the binary stream is closed by replace_atomically

    return replace_atomically(path, write)
