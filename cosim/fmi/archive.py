"""Safe extraction of untrusted zip archives (FMUs, SSPs).

FMUs and SSP files come from unknown tools. Before anything is written, every entry is
checked: no absolute paths, drive letters or ``..`` components, no symbolic links, no more
than ``max_entries`` entries and ``max_bytes`` uncompressed in all; a corrupt, truncated or
empty archive is refused with a clear message. The folder is removed again on any failure.
"""

from __future__ import annotations

import shutil
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from cosim.errors import SystemDescriptionError

__all__ = ["check_archive", "extract_archive", "MAX_ENTRIES", "MAX_BYTES"]

MAX_ENTRIES = 20_000
MAX_BYTES = 2 * 1024**3  # 2 GiB uncompressed


def check_archive(path: Path, max_entries: int = MAX_ENTRIES, max_bytes: int = MAX_BYTES) -> list[zipfile.ZipInfo]:
    """The entries of the zip archive at ``path`` once every one has passed the checks.

    Raises
    ------
    SystemDescriptionError
        Naming the archive and the offending entry or limit.
    """
    path = Path(path)
    if not path.is_file():
        raise SystemDescriptionError(f"{path}: no such file")
    try:
        with zipfile.ZipFile(path) as archive:
            entries = archive.infolist()
    except zipfile.BadZipFile as error:
        raise SystemDescriptionError(f"{path}: not a valid zip archive (corrupt or truncated): {error}") from None
    except OSError as error:
        raise SystemDescriptionError(f"{path}: cannot read: {error}") from None
    if not entries:
        raise SystemDescriptionError(f"{path}: the archive is empty")
    if len(entries) > max_entries:
        raise SystemDescriptionError(f"{path}: {len(entries)} entries, more than the limit of {max_entries}")
    total = 0
    for entry in entries:
        name = entry.filename
        pure = PurePosixPath(name.replace("\\", "/"))
        if pure.is_absolute() or name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
            raise SystemDescriptionError(f"{path}: entry {name!r} has an absolute path")
        if ".." in pure.parts:
            raise SystemDescriptionError(f"{path}: entry {name!r} would land outside the extraction folder")
        if stat.S_ISLNK(entry.external_attr >> 16):
            raise SystemDescriptionError(f"{path}: entry {name!r} is a symbolic link")
        total += entry.file_size
        if total > max_bytes:
            raise SystemDescriptionError(f"{path}: more than {max_bytes} bytes uncompressed (limit)")
    return entries


def extract_archive(path: Path, prefix: str = "hopper-cosim-", max_entries: int = MAX_ENTRIES,
                    max_bytes: int = MAX_BYTES, folder: Path | None = None) -> Path:
    """Check and extract ``path`` into ``folder`` (an empty one) or a new temporary folder;
    returns it (the caller removes it).

    Raises
    ------
    SystemDescriptionError
        If a check fails or an entry cannot be read back (CRC error of a damaged archive); the
        folder is removed first.
    """
    entries = check_archive(path, max_entries, max_bytes)
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix=prefix))
    try:
        with zipfile.ZipFile(path) as archive:
            for entry in entries:
                archive.extract(entry, folder)
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, zlib.error) as error:
        shutil.rmtree(folder, ignore_errors=True)
        raise SystemDescriptionError(f"{path}: cannot extract: {error}") from None
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return folder
