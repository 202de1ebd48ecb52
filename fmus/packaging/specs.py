"""The FMUs this project builds, the files each is made from, and their source digest.

Each FMU carries the digest of the sources it was built from (``resources/source-digest.txt``),
so a stale FMU can be told from a fresh one without rebuilding.
"""

from __future__ import annotations

import hashlib
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

from toolchain.cache import cache_dir as fmu_cache_dir

__all__ = ["FmuSpec", "FMUS", "FMI_VERSIONS", "fmu_set", "ROOT", "FMUS_DIR", "ADAPTERS_DIR", "C_DIR", "DIGEST_ENTRY",
           "c_sources", "fmu_cache_dir", "source_digest", "is_fresh"]

PACKAGING_DIR = Path(__file__).resolve().parent
FMUS_DIR = PACKAGING_DIR.parent
ROOT = FMUS_DIR.parent
ADAPTERS_DIR = FMUS_DIR / "adapters"
C_DIR = FMUS_DIR / "c"
TOOLCHAIN_DIR = ROOT / "toolchain"
DIGEST_ENTRY = "resources/source-digest.txt"
# Files every FMU's digest covers: the build itself (a change to how an FMU is made is a change
# to the FMU) and the adapters' shared support module.
_COMMON_SOURCES = ("packaging/specs.py", "packaging/descriptions.py", "packaging/units.py", "adapters/hopper_fmu_support.py")


def c_sources() -> list[Path]:
    """The C files, the variable table they are generated from and their build (the digest covers them)."""
    return (sorted(C_DIR.glob("*.[ch]")) + [ADAPTERS_DIR / "force_controller_fmu.py", PACKAGING_DIR / "c_fmu.py",
                                              TOOLCHAIN_DIR / "compiler.py"])


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: a pythonfmu adapter module (in ``fmus/``) with the physics package it carries,
    or (``kind == "c"``) the C controller."""

    model_name: str
    module: str
    package: str
    kind: str = "python"
    needs: tuple[str, ...] = ()
    """Python packages the FMU imports besides what it carries (found where the build found them)."""
    helpers: tuple[str, ...] = ()
    """Other adapter modules the adapter builds on (packed beside it)."""
    fmi_version: int = 2
    """The FMI version of a Python FMU (pythonfmu for 2, pythonfmu3 for 3); the C kinds say theirs."""
    adapter: str = ""
    """The adapter class in :attr:`module` (default: the model name)."""
    exercise: str = ""
    """Python code that runs the paths of the FMU's code that import lazily, run at the build of
    a self-contained FMU so that the standard-library modules they import are found and carried
    (numpy's generator imports ``secrets`` only when the ground's random terrain draws)."""

    @property
    def adapter_class(self) -> str:
        """The name of the adapter class the FMU's class derives from."""
        return self.adapter or self.model_name

    @property
    def binding(self) -> str:
        """The adapters' module for this FMI version (``hopper_fmi2`` or ``hopper_fmi3``)."""
        return f"hopper_fmi{self.fmi_version}"

    @property
    def script(self) -> Path:
        """The pythonfmu adapter module."""
        return ADAPTERS_DIR / f"{self.module}.py"

    @property
    def sources(self) -> list[Path]:
        """Every file whose content goes into the FMU (the digest covers them all)."""
        files = [FMUS_DIR / name for name in _COMMON_SOURCES]
        if self.kind in ("c", "c3"):
            return files + c_sources()
        package = ROOT / self.package
        files += [self.script, ADAPTERS_DIR / f"{self.binding}.py", *(ADAPTERS_DIR / f"{name}.py" for name in self.helpers)]
        from fmus.packaging.python_host import loader_files

        files += [PACKAGING_DIR / "python_fmu.py", PACKAGING_DIR / "python_host.py", PACKAGING_DIR / "cpython.py", PACKAGING_DIR / "fmi3_header.py",
                  *loader_files(self.fmi_version)]
        files += sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)
        return files


_PYTHON_FMUS = (
    FmuSpec("HopperPlant", "hopper_plant_fmu", "plant"),
    FmuSpec("Ground", "ground_fmu", "ground", needs=("numpy",),  # numpy for the random terrain only
            exercise="import ground; ground.random_terrain(0, 3)"),
    FmuSpec("ForceController", "force_controller_fmu", "controller"),
    FmuSpec("PredictiveController", "predictive_controller_fmu", "controller"),
    FmuSpec("Sensors", "sensors_fmu", "plant"),
    FmuSpec("AdaptiveController", "adaptive_controller_fmu", "controller", helpers=("predictive_controller_fmu",)),
)
_C_FMUS = (
    FmuSpec("ForceControllerC", "force_controller_fmu", "controller", kind="c"),
    FmuSpec("ForceControllerC3", "force_controller_fmu", "controller", kind="c3", fmi_version=3),
)
# The Python FMUs again as FMI 3.0 (pythonfmu3): the same adapters, a "3" after the model name.
_PYTHON_FMI3_FMUS = tuple(replace(spec, model_name=f"{spec.model_name}3", fmi_version=3, adapter=spec.model_name)
                          for spec in _PYTHON_FMUS)
FMUS = _PYTHON_FMUS + _C_FMUS + _PYTHON_FMI3_FMUS
"""Every FMU this project builds."""

FMI_VERSIONS = ("2", "3", "all")
"""What ``--fmi-version`` takes: the version of the Python FMUs (the C controller is built in both)."""


def fmu_set(fmi_version: str = "2") -> tuple[FmuSpec, ...]:
    """The FMUs of one ``--fmi-version``: the Python FMUs in that FMI version and both C
    controllers ("all": every FMU)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    if fmi_version == "all":
        return FMUS
    return (_PYTHON_FMUS if fmi_version == "2" else _PYTHON_FMI3_FMUS) + _C_FMUS


def source_digest(spec: FmuSpec, self_contained: bool = False) -> str:
    """SHA-256 over the sources of one FMU, the pythonfmu version (and pythonfmu3's for an FMI 3
    Python FMU) and, for a Python FMU, the record of the Python it is built for (another Python
    makes another FMU); for a self-contained one also how it is bundled and the versions of the
    packages it carries."""
    import pythonfmu

    digest = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    if spec.kind == "python" and spec.fmi_version == 3:
        import pythonfmu3

        digest.update(f"pythonfmu3 {pythonfmu3.__version__}\n".encode())
    if spec.kind == "python":
        from fmus.packaging.python_host import host_record

        digest.update(host_record(spec.needs).encode())
    if spec.kind == "python" and self_contained:
        import importlib.metadata

        digest.update(b"self-contained\0" + (PACKAGING_DIR / "self_contained.py").read_bytes())
        digest.update("".join(f"{name} {importlib.metadata.version(name)}\n" for name in spec.needs).encode())
    for path in spec.sources:
        digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def is_fresh(fmu: Path, spec: FmuSpec, self_contained: bool = False) -> bool:
    """True if ``fmu`` exists and was built from the current sources (self-contained, or not, as asked)."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            return archive.read(DIGEST_ENTRY).decode().strip() == source_digest(spec, self_contained)
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
