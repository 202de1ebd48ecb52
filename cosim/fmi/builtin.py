"""``builtin:NAME`` FMU references: this project's FMUs, each built on first use or when stale."""

from __future__ import annotations

import functools
from pathlib import Path

from cosim.errors import SystemDescriptionError

__all__ = ["resolve_builtin", "builtin_set", "fmi3_twin", "fmi2_name", "BUILTIN_PREFIX"]

BUILTIN_PREFIX = "builtin:"


def resolve_builtin(reference: str, build_dir: Path | None = None, self_contained: bool = False) -> Path:
    """The path of the built FMU ``reference`` names, building it when missing or stale.

    Parameters
    ----------
    reference : str
        ``builtin:`` and a model name of :data:`fmus.packaging.FMUS` (``HopperPlant``, ``Ground``,
        ``ForceController``, ``PredictiveController``, ``Sensors``, ``AdaptiveController``, the
        same with a 3 for their FMI 3 versions, ``ForceControllerC``, ``ForceControllerC3``).
    build_dir : Path, optional
        Where the FMUs live (default: :func:`fmus.packaging.fmu_cache_dir`, its ``self-contained``
        folder for self-contained ones).
    self_contained : bool
        A Python FMU that carries the CPython it runs on (``build --self-contained``).
    """
    from fmus.packaging import FMUS, build_fmu, fmu_cache_dir, is_fresh

    name = reference[len(BUILTIN_PREFIX):]
    specs = {spec.model_name: spec for spec in FMUS}
    if name not in specs:
        raise SystemDescriptionError(f"{reference!r}: no such built-in FMU; known: {', '.join(specs)}")
    out = Path(build_dir) if build_dir is not None else fmu_cache_dir() / ("self-contained" if self_contained else "")
    target = out / f"{name}.fmu"
    if not is_fresh(target, specs[name], self_contained):
        build_fmu(specs[name], out, self_contained)
    return target


def builtin_set(fmi_version: str = "2", build_dir: Path | None = None) -> list[Path]:
    """The paths of the FMUs of one ``--fmi-version`` (:func:`fmus.packaging.fmu_set`), every
    stale one built: what a sweep's workers get, and what a run of the shipped systems may use."""
    from fmus.packaging import fmu_set

    return [resolve_builtin(f"{BUILTIN_PREFIX}{spec.model_name}", build_dir) for spec in fmu_set(fmi_version)]


@functools.cache
def _python_pairs() -> dict[str, str]:
    """FMI 2 model name -> FMI 3 model name, for the Python FMUs built in both versions (the
    list is fixed for the process; the checks of every run ask)."""
    from fmus.packaging import FMUS

    return {spec.adapter_class: spec.model_name for spec in FMUS if spec.kind == "python" and spec.fmi_version == 3}


@functools.cache
def _fmi2_names() -> dict[str, str]:
    """FMI 3 model name -> FMI 2 model name (:func:`_python_pairs` the other way)."""
    return {fmi3: fmi2 for fmi2, fmi3 in _python_pairs().items()}


def fmi3_twin(reference: str) -> str | None:
    """The FMI 3 version of a ``builtin:`` FMI 2 Python FMU (``builtin:HopperPlant`` gives
    ``builtin:HopperPlant3``); None for anything else (a path, a C controller, an FMI 3 one)."""
    if not reference.startswith(BUILTIN_PREFIX):
        return None
    twin = _python_pairs().get(reference[len(BUILTIN_PREFIX):])
    return f"{BUILTIN_PREFIX}{twin}" if twin else None


def fmi2_name(reference: str) -> str:
    """``reference`` with an FMI 3 Python FMU named by its FMI 2 version (``builtin:Sensors3``
    gives ``builtin:Sensors``): what the checks that know our FMUs by name compare."""
    if reference.startswith(BUILTIN_PREFIX):
        fmi2 = _fmi2_names().get(reference[len(BUILTIN_PREFIX):])
        if fmi2 is not None:
            return f"{BUILTIN_PREFIX}{fmi2}"
    return reference
