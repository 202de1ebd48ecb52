"""Build a Python FMU, FMI 2.0 (pythonfmu) or FMI 3.0 (pythonfmu3): the adapter with the
physics package it wraps, self-contained.

The FMU's script is written here: one class named after the FMU that derives from the adapter
and from its FMI version's binding (``class HopperPlant3(HopperPlant, Fmi3Slave)``), so both
versions run the same adapter code. pythonfmu (or pythonfmu3) packs that script with the
adapter, the binding, the shared support module, the physics package and its own Python part
into ``resources/``, so an FMU runs from any working directory and needs neither this project
nor pythonfmu installed. Its model description is then completed
(:mod:`fmus.packaging.descriptions`), the source digest added, and our loader put in as its
binary with the record of its Python (:mod:`fmus.packaging.python_host`), so that native hosts
run it too. A self-contained FMU also carries the CPython it runs on
(:mod:`fmus.packaging.self_contained`).
"""

from __future__ import annotations

import importlib
import io
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

from fmus.packaging.descriptions import complete_fmi3_model_description, complete_model_description
from fmus.packaging.python_host import loader_entries
from fmus.packaging.specs import ADAPTERS_DIR, DIGEST_ENTRY, ROOT, FmuSpec, source_digest
from toolchain.atomic import write_atomically

__all__ = ["build_python_fmu", "fmu_script", "script_module"]


def _rewrite(fmu: Path, target: Path, description: bytes, digest: str, added: dict[str, bytes],
             resources: Path | None = None) -> None:
    """Copy ``fmu`` to ``target`` with a new model description, the digest and the ``added``
    entries, atomically. An added binary takes the place of pythonfmu's, which moves into a
    ``pythonfmu/`` folder beside it (where our loader finds it). Files under the folder
    ``resources`` that the FMU does not have are added to its ``resources/`` (a bundled runtime,
    bytecode)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as result:
        names = set(source.namelist())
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
        for path in sorted(resources.rglob("*")) if resources is not None else ():
            name = f"resources/{path.relative_to(resources).as_posix()}"
            if path.is_file() and name not in names and name not in added:
                result.write(path, name)
    write_atomically(target, buffer.getvalue())


def script_module(spec: FmuSpec) -> str:
    """The module name of the FMU's script, ``hopper_plant_fmi3`` for HopperPlant3: unique to
    the FMU and its version, so that FMUs of either version load into one process side by side
    (pythonfmu imports it by name; a name taken by another FMU would be that FMU's module)."""
    snake = re.sub(r"(?<!^)(?=[A-Z])", "_", spec.adapter_class).lower()
    return f"{snake}_fmi{spec.fmi_version}"


def fmu_script(spec: FmuSpec) -> str:
    """The FMU's script: its class, the adapter's on its FMI version's binding.

    The class defines ``__init__`` although it only calls the adapter's: pythonfmu 0.7 runs the
    script again in the module's namespace at every instantiation and releases one reference
    to that namespace it never took; a function defined in the class body holds one per run,
    so the module outlives any number of instances (without one, the second instantiation in
    a process finds a freed module).
    """
    adapter = importlib.import_module(f"fmus.adapters.{spec.module}")
    base = f"Fmi{spec.fmi_version}Slave"
    summary = (getattr(adapter, spec.adapter_class).__doc__ or "").strip().splitlines()[0]
    return (f'"""{spec.model_name}: the FMI {spec.fmi_version}.0 co-simulation FMU of {spec.module}.{spec.adapter_class} '
            f'(written by the build)."""\n\n'
            f"from {spec.binding} import {base}, SharedValues\n"
            f"from {spec.module} import {spec.adapter_class} as Adapter\n\n\n"
            f"class {spec.model_name}(SharedValues, Adapter, {base}):\n"
            f'    """{summary}"""\n\n'
            "    def __init__(self, **kwargs) -> None:  # see fmus/packaging/python_fmu.py: keeps this module alive\n"
            "        super().__init__(**kwargs)\n")


def build_python_fmu(spec: FmuSpec, out_dir: Path, self_contained: bool = False) -> Path:
    """Build the Python FMU ``spec`` into ``out_dir`` (an existing folder) and return its path;
    ``self_contained``: with the CPython it runs on inside (:mod:`fmus.packaging.self_contained`)."""
    if spec.fmi_version == 3:
        from pythonfmu3 import FmuBuilder

        # pythonfmu3 0.3.4 writes canHandleVariableCommunicationStepSize false unless told.
        options = {"canGetAndSetFMUState": True, "canSerializeFMUState": True, "canHandleVariableCommunicationStepSize": True}
    else:
        from pythonfmu import FmuBuilder

        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
    adapter = importlib.import_module(f"fmus.adapters.{spec.module}")
    with tempfile.TemporaryDirectory(prefix="hopper-fmu-") as scratch:
        staging = Path(scratch)
        # Stage a clean copy of the sources (no caches) for pythonfmu to pack.
        script = staging / f"{script_module(spec)}.py"
        script.write_text(fmu_script(spec))
        modules = [staging / f"{name}.py" for name in ("hopper_fmu_support", spec.binding, spec.module, *spec.helpers)]
        for module in modules:
            shutil.copy2(ADAPTERS_DIR / module.name, module)
        shutil.copytree(ROOT / spec.package, staging / spec.package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        raw = FmuBuilder.build_FMU(script, dest=staging / "raw", project_files=[*modules, staging / spec.package], **options)
        starts = {var.name: var.start for var in adapter.VARIABLES if var.start is not None}
        complete = complete_fmi3_model_description if spec.fmi_version == 3 else complete_model_description
        with zipfile.ZipFile(raw) as archive:
            description = complete(archive.read("modelDescription.xml"), adapter.DIRECT_FEEDTHROUGH, starts)
        bundled, libraries = None, ()
        if self_contained:
            from fmus.packaging.self_contained import bundle_runtime, system_libraries

            with zipfile.ZipFile(raw) as archive:
                archive.extractall(staging / "unpacked")
            bundled = staging / "unpacked" / "resources"
            bundle_runtime(bundled, script_module(spec), spec.needs, spec.exercise)
            libraries = tuple(system_libraries(staging / "unpacked"))  # the runtime's and pythonfmu's library's
        target = out_dir / f"{spec.model_name}.fmu"
        _rewrite(Path(raw), target, description, source_digest(spec, self_contained),
                 loader_entries(spec.model_name, spec.needs, spec.fmi_version, self_contained, libraries), bundled)
    return target
