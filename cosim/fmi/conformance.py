"""Standards check of any FMU file, with readable findings instead of exceptions.

A finding is one of three kinds, and ``hopper-cosim validate`` exits by the worst:

- ``not an FMU``: the file is missing, is not a zip archive or has no model description
  (exit 2, as any bad input);
- ``error``: what ``fmpy.validation.validate_fmu`` reports and the standard forbids; a host may
  refuse such an FMU (exit 1);
- ``warning``: what the standard only asks for and every host we run accepts without it
  (:data:`WARNINGS`; exit 0).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Finding", "WARNINGS", "NOT_AN_FMU", "ERROR", "WARNING", "validate_fmu_file", "check_fmu_file"]

NOT_AN_FMU, ERROR, WARNING = "not an FMU", "error", "warning"

# fmpy's findings that hosts accept, each with why it is only a warning. pythonfmu writes no
# InitialUnknowns for its outputs; fmpy's simulate_fmu and hopper-cosim run such an FMU as it
# is (tests/cli/test_own_controller.py runs one).
WARNINGS = {
    "ModelStructure/InitialUnknowns does not contain the expected set of variables":
        "the standard asks a model description to list its outputs' initial unknowns; fmpy and hopper-cosim run the FMU "
        "without them (pythonfmu does not write them)",
}


@dataclass(frozen=True)
class Finding:
    """One finding of :func:`check_fmu_file`: its kind (``not an FMU``, ``error`` or ``warning``) and text."""

    kind: str
    text: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.text}"


def _kind_of(problem: str) -> Finding:
    for start, why in WARNINGS.items():
        if problem.startswith(start):
            return Finding(WARNING, f"{problem} ({why})")
    return Finding(ERROR, problem)


def check_fmu_file(path: Path) -> list[Finding]:
    """The findings of the FMU at ``path``, each with its kind (empty: none)."""
    from fmpy.validation import validate_fmu

    if not path.is_file():
        return [Finding(NOT_AN_FMU, "no such file")]
    if not zipfile.is_zipfile(path):
        return [Finding(NOT_AN_FMU, "the file is not a zip archive")]
    try:
        with zipfile.ZipFile(path) as archive:
            if "modelDescription.xml" not in archive.namelist():
                return [Finding(NOT_AN_FMU, "the archive has no modelDescription.xml")]
        return [_kind_of(problem) for problem in validate_fmu(str(path))]
    except Exception as error:  # fmpy raises many kinds on malformed descriptions
        return [Finding(ERROR, f"cannot read the model description: {error}")]


def validate_fmu_file(path: Path) -> list[str]:
    """The findings of :func:`check_fmu_file` as text, ``kind: text`` (empty: none)."""
    return [str(finding) for finding in check_fmu_file(path)]
