"""Checking an FMU in a native (C or C++) host, as the ecos command line or the FMU Compliance
Checker would run it, and what such a host needs for pythonfmu FMUs made elsewhere.

:func:`check_native_host` runs the FMU's binary for this platform in ``native/host_check.c``
(compiled at first use into the cache), a host with nothing of Python in it, in a bare
environment (``PATH=/usr/bin:/bin`` and a ``HOME``, nothing else): instantiate, initialize, ten
steps, terminate, free. This project's Python FMUs bring their interpreter in themselves
(``fmus/c/python_loader.c``). A pythonfmu FMU made elsewhere calls into Python without linking
libpython, so a native host fails to load it (``undefined symbol: _Py_NoneStruct``) unless
libpython is preloaded: then the check runs it again so, and says whether that helps.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from toolchain.cache import native_dir
from toolchain.compiler import CompilationError, compile_c

__all__ = ["libpython_path", "is_missing_python_symbol", "native_host_hint", "HostCheck", "check_native_host"]

_HOST_SOURCE = Path(__file__).with_name("native") / "host_check.c"
_STEPS, _STEP = 10, 1e-3


def libpython_path() -> Path | None:
    """The shared libpython of this interpreter, or None for a statically linked Python (the
    library our FMUs' loader records, :func:`fmus.packaging.python_host.libpython`)."""
    from fmus.packaging.cpython import libpython

    library, _ = libpython()
    return Path(library) if library else None


def is_missing_python_symbol(message: str) -> bool:
    """Whether a loader error says Python's own symbols are missing from the process."""
    return "undefined symbol: _Py" in message or "undefined symbol: Py" in message


def native_host_hint() -> str:
    """How to run pythonfmu FMUs in a native engine, with this machine's paths."""
    library = libpython_path()
    preload = f"LD_PRELOAD={library}" if library else "LD_PRELOAD=<path to libpython3.X.so.1.0>"
    site = sysconfig.get_paths()["purelib"]
    return (
        "pythonfmu FMUs made elsewhere call into Python but their binary does not link libpython: a native (C or C++) "
        f"host must preload it, e.g. `{preload} PYTHONHOME={sys.base_prefix} PYTHONPATH={site} ecos ...`, with numpy and "
        "pythonfmu on that Python path. Python hosts (fmpy, ecospy, libcosimpy) need nothing, and neither do this "
        "project's FMUs (their binary loads the Python they were built with)."
    )


@dataclass
class HostCheck:
    """Outcome of running an FMU's binary in the native host, in a bare environment and, where
    that fails for want of Python's symbols, with libpython preloaded.

    Attributes
    ----------
    fmu : Path
    binary : str or None
        The binary's file name.
    outcome : str
        The host's last line: ``stepped N``, ``no instance: ...``, ``failed: ...`` or ``cannot load: ...``.
    log : list of str
        What the FMU logged meanwhile.
    preloaded : str or None
        The outcome with libpython preloaded (and this Python's paths set), when that was tried.
    """

    fmu: Path
    binary: str | None
    outcome: str
    log: list[str] = field(default_factory=list)
    preloaded: str | None = None

    @property
    def steps(self) -> bool:
        """Whether it loaded, initialized, stepped, terminated and was freed."""
        return self.outcome.startswith("stepped")

    @property
    def steps_with_preload(self) -> bool:
        return bool(self.preloaded and self.preloaded.startswith("stepped"))


def _host() -> Path:
    """The native host, compiled once per source into the cache (beside the compiled pass's library)."""
    import hashlib

    import fmpy

    digest = hashlib.sha256(_HOST_SOURCE.read_bytes()).hexdigest()[:16]
    executable = native_dir() / f"host-check-{digest}"
    if not executable.exists():
        headers = Path(fmpy.__file__).parent / "c-code"
        try:
            compile_c([_HOST_SOURCE], executable, ["-O1", "-std=c99", f"-I{headers}"], ["-ldl"], what="the native test host")
        except CompilationError as error:
            raise RuntimeError(f"cannot build the native test host: {error}") from None
    return executable


def check_native_host(fmu: Path) -> HostCheck:
    """Run the FMU's binary for this platform in the native host, in a bare environment.

    Raises
    ------
    RuntimeError
        Without a C compiler, or if the FMU has no binary for this platform.
    """
    from fmpy import platform, platform_tuple, read_model_description, sharedLibraryExtension

    from cosim.fmi.archive import extract_archive

    host = _host()
    description = read_model_description(str(fmu))
    folder = extract_archive(Path(fmu), prefix="hopper-cosim-host-")
    home = Path(tempfile.mkdtemp(prefix="hopper-cosim-host-home-"))
    try:
        fmi3 = description.fmiVersion.startswith("3")
        kind = description.coSimulation
        if kind is None:
            raise RuntimeError(f"{fmu}: not a co-simulation FMU")
        binary = folder / "binaries" / (platform_tuple if fmi3 else platform) / f"{kind.modelIdentifier}{sharedLibraryExtension}"
        if not binary.exists():
            raise RuntimeError(f"{fmu}: no binary for {platform_tuple if fmi3 else platform} ({binary.name})")
        resources = folder / "resources"
        arguments = [str(host), "3" if fmi3 else "2", str(binary), str(resources) if fmi3 else resources.as_uri(),
                     description.instantiationToken if fmi3 else description.guid, "check", str(_STEPS), repr(_STEP)]
        bare = {"PATH": "/usr/bin:/bin", "HOME": str(home)}

        def run(environment: dict) -> tuple[str, list[str]]:
            done = subprocess.run(arguments, capture_output=True, text=True, env=environment, timeout=120)
            lines = [line for line in done.stdout.splitlines() if line.strip()]
            outcome = lines[-1] if lines and not lines[-1].startswith("log ") else f"crashed (exit code {done.returncode})"
            return outcome, [line[4:] for line in lines if line.startswith("log ")]

        outcome, log = run(bare)
        preloaded = None
        library = libpython_path()
        if is_missing_python_symbol(outcome) and library is not None:
            preloaded, _ = run({**bare, "LD_PRELOAD": str(library), "PYTHONHOME": sys.base_prefix,
                                "PYTHONPATH": sysconfig.get_paths()["purelib"]})
        return HostCheck(Path(fmu), binary.name, outcome, log, preloaded)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        shutil.rmtree(home, ignore_errors=True)
