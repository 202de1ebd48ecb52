"""Temporary folders that go away with the process that made them, or with the next run after
it was killed.

Every folder is named ``hopper-cosim-KIND-PID-XXXX`` in the temporary folder. It is removed when
its process exits normally, worker processes of a pool included (they leave through
multiprocessing, which skips ``atexit``; a multiprocessing finalizer runs there). A process
killed with ``kill -9`` runs nothing: the next process that makes a scratch folder removes the
folders of processes that no longer exist, so nothing piles up.
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["PREFIX", "scratch_folder", "remove_stale_folders", "remove_own_folders"]

PREFIX = "hopper-cosim-"
_NAME = re.compile(rf"^{PREFIX}[a-z]+-(\d+)-")
_MINE: list[Path] = []
_swept = False


def remove_own_folders() -> None:
    """Remove this process's scratch folders now (a process about to end without its exit
    handlers: an orphaned worker, a process leaving through ``os._exit``)."""
    for folder in _MINE:
        shutil.rmtree(folder, ignore_errors=True)
    _MINE.clear()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive, and not ours to clean
        return True
    return True


def remove_stale_folders(directory: str | os.PathLike | None = None) -> list[Path]:
    """Remove the scratch folders of processes that no longer run; returns those removed."""
    removed = []
    base = Path(directory) if directory is not None else Path(tempfile.gettempdir())
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _NAME.match(entry.name)
        if match and entry.is_dir() and int(match.group(1)) != os.getpid() and not _alive(int(match.group(1))):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


def _forget_parent() -> None:
    # In a forked child (a pool worker): the parent's folders are the parent's to remove, and
    # multiprocessing has dropped the parent's finalizers, so the child registers its own.
    global _swept
    _MINE.clear()
    _swept = False


os.register_at_fork(after_in_child=_forget_parent)


def scratch_folder(kind: str) -> Path:
    """A new empty folder for ``kind`` (letters only: ``fmu``, ``worker``), removed at process exit.

    The first call in a process also removes the stale folders of dead processes.
    """
    global _swept
    if not kind.isalpha() or not kind.islower():
        raise ValueError(f"scratch_folder: kind must be lower-case letters, got {kind!r}")
    if not _swept:
        _swept = True
        remove_stale_folders()
        atexit.register(remove_own_folders)
        if "multiprocessing" in sys.modules:
            import multiprocessing.util

            # Pool workers end through os._exit after multiprocessing's own exit handlers
            # (a process that never loaded multiprocessing is none: it spares the 9 ms import).
            multiprocessing.util.Finalize(None, remove_own_folders, exitpriority=10)
    folder = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{kind}-{os.getpid()}-"))
    _MINE.append(folder)
    return folder
