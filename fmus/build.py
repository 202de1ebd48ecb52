"""Build the three FMUs from the Python sources, self-contained and standards-complete.

pythonfmu packs each adapter with the physics package it wraps (and the shared support
module) into ``resources/``, so an FMU runs in any Python process that has numpy and the
pythonfmu runtime, from any working directory. Its FMI 2 model description is then completed
here, at build time, instead of switching validation off:

- ``UnitDefinitions`` and a ``unit`` on every Real, read from the unit at the end of the
  variable's description ("Toe force [N]");
- ``ModelStructure``: ``Outputs`` with their real input dependencies (none for the plant, all
  inputs for the ground and the controller) and ``InitialUnknowns`` for every output.

``ForceControllerC`` is built from C sources by the system's C compiler (:mod:`fmus.build_c`).

Each FMU carries the digest of the sources it was built from (``resources/source-digest.txt``),
so a stale FMU can be told from a fresh one without rebuilding.
"""

from __future__ import annotations

import hashlib
import importlib
import io
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FmuSpec", "FMUS", "build_fmus", "default_build_dir", "source_digest", "is_fresh", "complete_model_description"]

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DIGEST_ENTRY = "resources/source-digest.txt"


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: a pythonfmu adapter module (in ``fmus/``) with the physics package it carries,
    or (``kind == "c"``) the C controller."""

    model_name: str
    module: str
    package: str
    kind: str = "python"

    @property
    def script(self) -> Path:
        return HERE / f"{self.module}.py"

    @property
    def sources(self) -> list[Path]:
        """Every file whose content goes into the FMU (the digest covers them all)."""
        files = [HERE / "build.py", HERE / "units.py", HERE / "hopper_fmu_support.py"]
        if self.kind in ("c", "c3"):
            from fmus.build_c import c_sources

            return files + c_sources()
        package = ROOT / self.package
        files += [self.script]
        files += sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)
        return files


FMUS = (
    FmuSpec("HopperPlant", "hopper_plant_fmu", "plant"),
    FmuSpec("Ground", "ground_fmu", "ground"),
    FmuSpec("ForceController", "force_controller_fmu", "controller"),
    FmuSpec("ForceControllerC", "force_controller_fmu", "controller", kind="c"),
    FmuSpec("ForceControllerC3", "force_controller_fmu", "controller", kind="c3"),
)


def default_build_dir() -> Path:
    """Where FMUs go by default: ``$HOPPER_COSIM_BUILD_DIR``, else ``build/fmus`` in a source
    checkout, else a per-user cache folder."""
    configured = os.environ.get("HOPPER_COSIM_BUILD_DIR")
    if configured:
        return Path(configured).expanduser()
    if (ROOT / "pyproject.toml").exists() and (ROOT / ".git").exists():
        return ROOT / "build" / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return cache / "hopper-cosim" / "fmus"


def source_digest(spec: FmuSpec) -> str:
    """SHA-256 over the sources of one FMU and the pythonfmu version."""
    import pythonfmu

    digest = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    for path in spec.sources:
        digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def is_fresh(fmu: Path, spec: FmuSpec) -> bool:
    """True if ``fmu`` exists and was built from the current sources."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            return archive.read(DIGEST_ENTRY).decode().strip() == source_digest(spec)
    except (OSError, KeyError, zipfile.BadZipFile):
        return False


def _unit(description: str) -> str | None:
    from fmus.hopper_fmu_support import unit_of

    return unit_of(description)


def complete_model_description(xml: bytes, direct_feedthrough: bool) -> bytes:
    """Add unit definitions, units and a complete ModelStructure to a pythonfmu description.

    Parameters
    ----------
    xml : bytes
        ``modelDescription.xml`` as pythonfmu wrote it.
    direct_feedthrough : bool
        Whether the outputs depend on the inputs of the same communication point.

    Raises
    ------
    ValueError
        If a Real variable's description names a unit that :mod:`fmus.units` does not define.
    """
    from fmus.units import BASE_UNITS

    root = ET.fromstring(xml)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    used: list[str] = []
    for variable in variables:
        real = variable.find("Real")
        if real is None:
            continue
        unit = _unit(variable.get("description", ""))
        if unit is None:
            continue
        if unit not in BASE_UNITS:
            raise ValueError(f"variable {variable.get('name')!r}: unit {unit!r} has no definition in fmus/units.py")
        real.set("unit", unit)
        if unit not in used:
            used.append(unit)

    # UnitDefinitions come right after CoSimulation in the FMI 2.0 schema.
    definitions = ET.Element("UnitDefinitions")
    for unit in used:
        element = ET.SubElement(definitions, "Unit", name=unit)
        ET.SubElement(element, "BaseUnit", {key: str(value) for key, value in BASE_UNITS[unit].items()})
    children = list(root)
    position = next(i for i, child in enumerate(children) if child.tag == "CoSimulation") + 1
    root.insert(position, definitions)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    index = {variable.get("name"): i + 1 for i, variable in enumerate(variables)}
    inputs = [index[v.get("name")] for v in variables if v.get("causality") == "input"]
    outputs = [index[v.get("name")] for v in variables if v.get("causality") == "output"]
    dependencies = " ".join(map(str, inputs)) if direct_feedthrough else ""
    kinds = " ".join("dependent" for _ in inputs) if direct_feedthrough else ""
    outputs_node = ET.SubElement(structure, "Outputs")
    initial_node = ET.SubElement(structure, "InitialUnknowns")
    for output in outputs:
        ET.SubElement(outputs_node, "Unknown", index=str(output), dependencies=dependencies, dependenciesKind=kinds)
        # Without a dependencies attribute an initial unknown may depend on every known.
        ET.SubElement(initial_node, "Unknown", index=str(output))
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def _rewrite(fmu: Path, target: Path, description: bytes, digest: str) -> None:
    """Copy ``fmu`` to ``target`` with a new model description and the digest, atomically."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as result:
        for item in source.infolist():
            if item.filename == "modelDescription.xml":
                continue
            result.writestr(item.filename, source.read(item.filename))
        result.writestr("modelDescription.xml", description)
        result.writestr(DIGEST_ENTRY, digest + "\n")
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(buffer.getvalue())
        os.replace(temporary, target)
    except BaseException:
        os.unlink(temporary)
        raise


def build_fmu(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into ``out_dir`` and return its path."""
    from pythonfmu import FmuBuilder

    out_dir.mkdir(parents=True, exist_ok=True)
    if spec.kind == "c":
        from fmus.build_c import build_c_fmu

        return build_c_fmu(out_dir, source_digest(spec))
    if spec.kind == "c3":
        from fmus.build_c import build_c3_fmu

        return build_c3_fmu(out_dir, source_digest(spec))
    adapter = importlib.import_module(f"fmus.{spec.module}")
    with tempfile.TemporaryDirectory(prefix="hopper-fmu-") as scratch:
        staging = Path(scratch)
        # Stage a clean copy of the sources (no caches) for pythonfmu to pack.
        script = staging / spec.script.name
        shutil.copy2(spec.script, script)
        shutil.copy2(HERE / "hopper_fmu_support.py", staging / "hopper_fmu_support.py")
        shutil.copytree(ROOT / spec.package, staging / spec.package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        raw = FmuBuilder.build_FMU(
            script, dest=staging / "raw",
            project_files=[staging / "hopper_fmu_support.py", staging / spec.package],
            canGetAndSetFMUstate=True, canSerializeFMUstate=True,
        )
        with zipfile.ZipFile(raw) as archive:
            description = complete_model_description(archive.read("modelDescription.xml"), adapter.DIRECT_FEEDTHROUGH)
        target = out_dir / f"{spec.model_name}.fmu"
        _rewrite(Path(raw), target, description, source_digest(spec))
    return target


def build_fmus(out_dir: Path | None = None, only_stale: bool = False) -> list[Path]:
    """Build all FMUs into ``out_dir`` (default :func:`default_build_dir`).

    Parameters
    ----------
    out_dir : Path, optional
        Destination folder.
    only_stale : bool
        Skip FMUs that are already built from the current sources.
    """
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    paths = []
    for spec in FMUS:
        target = out_dir / f"{spec.model_name}.fmu"
        if only_stale and is_fresh(target, spec):
            paths.append(target)
            continue
        paths.append(build_fmu(spec, out_dir))
    return paths
