"""Build this project's FMUs: the list, the build of each kind, and freshness by source digest.

``build_fmus`` is the entry point; :mod:`fmus.packaging.specs` lists the FMUs and their sources,
:mod:`fmus.packaging.python_fmu` builds the pythonfmu ones, :mod:`fmus.packaging.c_fmu` the C ones,
:mod:`fmus.packaging.descriptions` completes model descriptions; the C compiler and atomic
writes are :mod:`toolchain`'s.
"""

from __future__ import annotations

from pathlib import Path

from fmus.packaging.specs import FMI_VERSIONS, FMUS, FmuSpec, fmu_cache_dir, fmu_set, is_fresh, source_digest

__all__ = ["FMUS", "FMI_VERSIONS", "FmuSpec", "build_fmu", "build_fmus", "fmu_cache_dir", "fmu_set", "is_fresh", "source_digest"]


def build_fmu(spec: FmuSpec, out_dir: Path, self_contained: bool = False) -> Path:
    """Build one FMU into ``out_dir`` and return its path; ``self_contained``: a Python FMU
    carries the CPython it runs on (:mod:`fmus.packaging.self_contained`; a C FMU needs none)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if spec.kind == "c":
        from fmus.packaging.c_fmu import build_c_fmu

        return build_c_fmu(out_dir, source_digest(spec))
    if spec.kind == "c3":
        from fmus.packaging.c_fmu import build_c3_fmu

        return build_c3_fmu(out_dir, source_digest(spec))
    from fmus.packaging.python_fmu import build_python_fmu

    return build_python_fmu(spec, out_dir, self_contained)


def build_fmus(out_dir: Path | None = None, only_stale: bool = False, fmi_version: str = "2",
               self_contained: bool = False) -> list[Path]:
    """Build the FMUs of one ``--fmi-version`` into ``out_dir`` (default :func:`fmu_cache_dir`).

    Parameters
    ----------
    out_dir : Path, optional
        Destination folder.
    only_stale : bool
        Skip FMUs that are already built from the current sources.
    fmi_version : str
        "2", "3" or "all" (:func:`fmu_set`): the version of the Python FMUs; the C controller
        is built in both versions either way.
    self_contained : bool
        Python FMUs that carry the CPython they run on (their host needs no Python).
    """
    out_dir = Path(out_dir) if out_dir is not None else fmu_cache_dir()
    paths = []
    for spec in fmu_set(fmi_version):
        target = out_dir / f"{spec.model_name}.fmu"
        if only_stale and is_fresh(target, spec, self_contained):
            paths.append(target)
            continue
        paths.append(build_fmu(spec, out_dir, self_contained))
    return paths
