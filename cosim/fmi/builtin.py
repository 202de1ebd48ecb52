"""``builtin:NAME`` FMU references: this project's FMUs, built on first use or when stale."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import SystemDescriptionError

__all__ = ["resolve_builtin", "BUILTIN_PREFIX"]

BUILTIN_PREFIX = "builtin:"


def resolve_builtin(reference: str, build_dir: Path | None = None) -> Path:
    """The path of the built FMU ``reference`` names, building the FMUs when missing or stale.

    Parameters
    ----------
    reference : str
        ``builtin:`` and a model name of :data:`fmus.packaging.FMUS` (``HopperPlant``, ``Ground``,
        ``ForceController``, ``PredictiveController``, ``ForceControllerC``, ``ForceControllerC3``).
    build_dir : Path, optional
        Where the FMUs live (default: :func:`fmus.packaging.fmu_cache_dir`).
    """
    from fmus.packaging import FMUS, build_fmus, fmu_cache_dir, is_fresh

    name = reference[len(BUILTIN_PREFIX):]
    specs = {spec.model_name: spec for spec in FMUS}
    if name not in specs:
        raise SystemDescriptionError(f"{reference!r}: no such built-in FMU; known: {', '.join(specs)}")
    out = Path(build_dir) if build_dir is not None else fmu_cache_dir()
    target = out / f"{name}.fmu"
    if not is_fresh(target, specs[name]):
        build_fmus(out, only_stale=True)
    return target
