"""Build a pythonfmu FMU: the adapter with the physics package it wraps, self-contained.

pythonfmu packs each adapter with the physics package it wraps, the shared support module and
its own Python part into ``resources/``, so an FMU runs from any working directory and needs
neither this project nor pythonfmu installed. Its model description is then completed
(:mod:`fmus.packaging.descriptions`), the source digest added, and our loader put in as its
binary with the record of its Python (:mod:`fmus.packaging.python_host`), so that native hosts
run it too.
"""

from __future__ import annotations

import importlib
import io
import shutil
import tempfile
import zipfile
from pathlib import Path

from fmus.packaging.descriptions import complete_model_description
from fmus.packaging.python_host import loader_entries
from fmus.packaging.specs import ADAPTERS_DIR, DIGEST_ENTRY, ROOT, FmuSpec, source_digest
from toolchain.atomic import write_atomically

__all__ = ["build_python_fmu"]


def _rewrite(fmu: Path, target: Path, description: bytes, digest: str, added: dict[str, bytes]) -> None:
    """Copy ``fmu`` to ``target`` with a new model description, the digest and the ``added``
    entries, atomically. An added binary takes the place of pythonfmu's, which moves into a
    ``pythonfmu/`` folder beside it (where our loader finds it)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as result:
        for item in source.infolist():
            if item.filename == "modelDescription.xml":
                continue
            name = item.filename
            if name in added and name.startswith("binaries/"):
                folder, _, file = name.rpartition("/")
                name = f"{folder}/pythonfmu/{file}"
            result.writestr(name, source.read(item.filename))
        result.writestr("modelDescription.xml", description)
        result.writestr(DIGEST_ENTRY, digest + "\n")
        for name, data in added.items():
            result.writestr(name, data)
    write_atomically(target, buffer.getvalue())


def build_python_fmu(spec: FmuSpec, out_dir: Path) -> Path:
    """Build the pythonfmu FMU ``spec`` into ``out_dir`` (an existing folder) and return its path."""
    from pythonfmu import FmuBuilder

    adapter = importlib.import_module(f"fmus.adapters.{spec.module}")
    support = ADAPTERS_DIR / "hopper_fmu_support.py"
    with tempfile.TemporaryDirectory(prefix="hopper-fmu-") as scratch:
        staging = Path(scratch)
        # Stage a clean copy of the sources (no caches) for pythonfmu to pack.
        script = staging / spec.script.name
        shutil.copy2(spec.script, script)
        shutil.copy2(support, staging / support.name)
        helpers = [staging / f"{name}.py" for name in spec.helpers]
        for helper in helpers:
            shutil.copy2(ADAPTERS_DIR / helper.name, helper)
        shutil.copytree(ROOT / spec.package, staging / spec.package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        raw = FmuBuilder.build_FMU(
            script, dest=staging / "raw",
            project_files=[staging / support.name, *helpers, staging / spec.package],
            canGetAndSetFMUstate=True, canSerializeFMUstate=True,
        )
        with zipfile.ZipFile(raw) as archive:
            starts = {var.name: var.start for var in adapter.VARIABLES if var.start is not None}
            description = complete_model_description(archive.read("modelDescription.xml"), adapter.DIRECT_FEEDTHROUGH, starts)
        target = out_dir / f"{spec.model_name}.fmu"
        _rewrite(Path(raw), target, description, source_digest(spec), loader_entries(spec.model_name, spec.needs))
    return target
