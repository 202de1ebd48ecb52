"""Putting a built FMU under its final name whole or not at all."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

__all__ = ["place_atomically"]


def place_atomically(data: bytes, target: Path) -> Path:
    """Write ``data`` to a temporary file beside ``target`` and rename it to ``target``.

    A reader (another process running the same build) never sees half an FMU. The temporary
    file is opened with ``"xb"``, not ``mkstemp``, so the FMU gets the umask's mode like any
    other file instead of 0600.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}-{uuid.uuid4().hex[:12]}.part")
    try:
        with open(temporary, "xb") as stream:
            stream.write(data)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target
