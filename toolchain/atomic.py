"""Files written whole or not at all: a temporary file in the same folder, then a rename.

An interrupted write (Ctrl-C, a kill, a full disk) never leaves a truncated file under the final
name, and a reader in another process (a sweep's worker running the same build) never sees half
a file.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = ["temporary_name", "replace_atomically", "write_atomically"]


def temporary_name(target: Path) -> Path:
    """A name beside ``target`` that no other process or thread picks: hidden, with the process
    id and a random part, ending in ``.part``."""
    return target.with_name(f".{target.name}.{os.getpid()}-{uuid.uuid4().hex[:12]}.part")


def replace_atomically(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write`` with a binary stream on a temporary file beside ``path``, then rename it
    to ``path``; on any exception the temporary file is removed and ``path`` is untouched.

    The temporary file is opened with ``open(..., "xb")`` rather than made by ``mkstemp``, so the
    result gets the mode of any new file (0666 less the umask), not mkstemp's 0600.

    Returns
    -------
    Path
        ``path``.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_name(target)
    try:
        with open(temporary, "xb") as stream:
            write(stream)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target


def write_atomically(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` (text is UTF-8 encoded) to ``path`` whole or not at all (see
    :func:`replace_atomically`)."""
    payload = data.encode() if isinstance(data, str) else data
    return replace_atomically(path, lambda stream: stream.write(payload))
