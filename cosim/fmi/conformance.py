"""Standards check of any FMU file, with readable problems instead of exceptions."""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["validate_fmu_file"]


def validate_fmu_file(path: Path) -> list[str]:
    """Problems of the FMU at ``path``: unreadable file or archive, or what
    ``fmpy.validation.validate_fmu`` reports about its model description (empty: none)."""
    from fmpy.validation import validate_fmu

    if not path.is_file():
        return ["no such file"]
    if not zipfile.is_zipfile(path):
        return ["not an FMU: the file is not a zip archive"]
    try:
        with zipfile.ZipFile(path) as archive:
            if "modelDescription.xml" not in archive.namelist():
                return ["not an FMU: the archive has no modelDescription.xml"]
        return list(validate_fmu(str(path)))
    except Exception as error:  # fmpy raises many kinds on malformed descriptions
        return [f"cannot read the model description: {error}"]
