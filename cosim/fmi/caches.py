"""Per-process caches for opening FMUs: extractions, parsed model descriptions, fmpy bindings.

A sweep or a reproduction opens the same FMUs run after run; each of these is done once per FMU
file and process. Everything cached here is only read after it is made.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from cosim.errors import SystemDescriptionError
from cosim.fmi.archive import check_archive, extract_archive
from cosim.scratch import scratch_folder

__all__ = ["extracted", "read_description", "signatures_cached", "drop_repeated_path_entries", "OPTIONAL_FUNCTIONS",
           "MissingFunction"]

# One extraction per FMU file and process: instances of the same FMU share its (read-only)
# folder, as FMI allows; a sweep or a reproduction then unpacks each FMU once, not once a run.
_EXTRACTED: dict[tuple, Path] = {}


def extracted(path: Path) -> Path:
    """The folder ``path`` is extracted into, once per FMU file (path, size, modification time)
    and process; a scratch folder removed when the process ends (:mod:`cosim.scratch`)."""
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    folder = _EXTRACTED.get(key)
    if folder is None or not (folder / "modelDescription.xml").exists():
        folder = extract_archive(path, folder=scratch_folder("fmu"))
        _EXTRACTED[key] = folder
    return folder


# Functions the standard makes optional in practice: bound only if the binary exports them, each
# with the capability flag that asks for it (a binary that lacks them loads, and a call that
# needs one says which).
OPTIONAL_FUNCTIONS = {
    **{f"fmi2{name}": "canGetAndSetFMUstate" for name in ("GetFMUstate", "SetFMUstate", "FreeFMUstate")},
    **{f"fmi2{name}": "canSerializeFMUstate" for name in ("SerializedFMUstateSize", "SerializeFMUstate", "DeSerializeFMUstate")},
    "fmi2GetDirectionalDerivative": "providesDirectionalDerivative",
    "fmi2SetRealInputDerivatives": "canInterpolateInputs", "fmi2GetRealOutputDerivatives": "maxOutputDerivativeOrder",
    "fmi2CancelStep": "canRunAsynchronuously",
    **{f"fmi2Get{kind}Status": "canRunAsynchronuously" for kind in ("", "Real", "Integer", "Boolean", "String")},
    **{f"fmi3{name}": "canGetAndSetFMUState" for name in ("GetFMUState", "SetFMUState", "FreeFMUState")},
    **{f"fmi3{name}": "canSerializeFMUState" for name in ("SerializedFMUStateSize", "SerializeFMUState", "DeserializeFMUState")},
    "fmi3GetDirectionalDerivative": "providesDirectionalDerivatives", "fmi3GetAdjointDerivative": "providesAdjointDerivatives",
    "fmi3GetOutputDerivatives": "maxOutputDerivativeOrder",
    **{f"fmi3{name}": "clocks" for name in ("GetClock", "SetClock", "GetIntervalDecimal", "GetIntervalFraction",
                                           "GetShiftDecimal", "GetShiftFraction", "SetIntervalDecimal", "SetIntervalFraction",
                                           "SetShiftDecimal", "SetShiftFraction", "EvaluateDiscreteStates", "ActivateModelPartition")},
}


class MissingFunction(RuntimeError):
    """An optional FMI function the FMU's binary does not export was called."""


class _Absent:
    """Stands in for an optional function the binary lacks: fmpy binds it like the others (it
    sets argnames, argtypes and restype), and a call says what is missing."""

    def __init__(self, name: str, library: str) -> None:
        self.name, self.library = name, library
        self.argnames = self.argtypes = self.restype = None

    def __call__(self, *arguments):
        raise MissingFunction(f"{Path(self.library).name} does not export {self.name}, which the FMU's "
                              f"{OPTIONAL_FUNCTIONS[self.name]} capability needs; the run cannot use it")


class _OptionalLibrary:
    """The FMU's loaded library as fmpy's binding sees it: optional functions it lacks come back
    as :class:`_Absent`, every other lookup is the library's own."""

    def __init__(self, library) -> None:
        self._library = library

    def __getattr__(self, name: str):
        try:
            return getattr(self._library, name)
        except AttributeError:
            if name in OPTIONAL_FUNCTIONS:
                return _Absent(name, self._library._name)
            raise


_FAST_SLAVES: dict[type, type] = {}


def signatures_cached(slave_class: type) -> type:
    """``slave_class`` (fmpy's FMU2Slave or FMU3Slave) made to bind its C functions from a
    per-class table. fmpy derives each function's argument types with ``inspect.signature`` on
    every instance, about 1 ms an FMU; the table is taken from the first instance and reused.

    This leans on fmpy 0.3's private ``_loadFunctions`` and ``_functions`` (the version range in
    ``pyproject.toml`` is pinned for it, and ``tests/fmus/test_startup_caches.py`` fails on an
    fmpy without them). Should they be missing anyway, fmpy's own binding is used as it is: the
    master's per-step calls do not depend on them (:mod:`cosim.fmi.binding`)."""
    fast = _FAST_SLAVES.get(slave_class)
    if fast is not None:
        return fast
    if not callable(getattr(slave_class, "_loadFunctions", None)):
        _FAST_SLAVES[slave_class] = slave_class
        return slave_class
    # Where the optional functions a binary lacks are bound to a stand-in (OPTIONAL_FUNCTIONS).
    signatures: dict[str, tuple] = {}

    def _loadFunctions(self) -> None:
        library, self.dll = self.dll, _OptionalLibrary(self.dll)
        try:
            _bind(self)
        finally:
            self.dll = library

    def _bind(self) -> None:
        if signatures:
            try:
                for name, (argnames, argtypes, restype) in signatures.items():
                    function = getattr(self.dll, name)
                    function.argnames, function.argtypes, function.restype = argnames, argtypes, restype
                    self._functions[name] = function
                return
            except AttributeError:  # a library without one of the functions: let fmpy say so
                getattr(self, "_functions", {}).clear()
        slave_class._loadFunctions(self)
        if not signatures and isinstance(getattr(self, "_functions", None), dict) \
                and not any(isinstance(f, _Absent) for f in self._functions.values()):
            signatures.update({name: (getattr(f, "argnames", None), f.argtypes, f.restype)
                               for name, f in self._functions.items()})

    fast = _FAST_SLAVES[slave_class] = type(slave_class.__name__, (slave_class,), {"_loadFunctions": _loadFunctions})
    return fast


def drop_repeated_path_entries() -> None:
    """pythonfmu puts the FMU's resources folder at the front of ``sys.path`` at every
    instantiation; without this, a sweep's worker would grow it by one entry per FMU and run.
    The first occurrence of each entry is the one imports use, so dropping repeats changes
    nothing else."""
    if len(sys.path) != len(set(sys.path)):
        sys.path[:] = list(dict.fromkeys(sys.path))


# Parsed model descriptions by FMU file (path, size, modification time): a sweep or a
# reproduction opens the same FMUs run after run. Descriptions are only read, never changed.
_DESCRIPTIONS: dict[tuple, Any] = {}


def read_description(path: Path):
    try:
        stat = path.stat()
    except OSError:
        stat = None
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns) if stat else None
    if key in _DESCRIPTIONS:
        return _DESCRIPTIONS[key]
    description = _parse_description(path)
    if key is not None:
        _DESCRIPTIONS[key] = description
    return description


def _parse_description(path: Path):
    from fmpy import read_model_description

    if path.is_dir():
        found = sorted(p.name for p in path.glob("*.fmu"))
        inside = f" (it holds {', '.join(found[:4])}{', ...' if len(found) > 4 else ''})" if found else ""
        raise SystemDescriptionError(f"{path}: a folder, not an FMU file; give one .fmu file{inside}")
    if not path.is_file():
        raise SystemDescriptionError(f"{path}: no such FMU file")
    names = [entry.filename for entry in check_archive(path)]
    if "modelDescription.xml" not in names:
        raise SystemDescriptionError(f"{path}: not an FMU: the archive has no modelDescription.xml")
    try:
        description = read_model_description(str(path), validate=False)
    except Exception as error:  # fmpy raises assorted errors on malformed descriptions
        raise SystemDescriptionError(f"{path}: cannot read the model description: {error}") from None
    if description.fmiVersion not in ("2.0", "3.0"):
        raise SystemDescriptionError(f"{path}: FMI {description.fmiVersion} is not supported (FMI 2.0 and 3.0 co-simulation)")
    if description.coSimulation is None:
        raise SystemDescriptionError(f"{path}: the FMU has no co-simulation interface (model exchange only)")
    return description
