"""What a native (C or C++) co-simulation engine needs to host a pythonfmu FMU.

pythonfmu's shared library calls into Python but does not link libpython: inside a Python
process (fmpy, ecospy, libcosimpy) the symbols are there; in a native process (the ecos and
libcosim command lines, ecos's one-process-per-FMU proxy) loading fails with
``undefined symbol: _Py_NoneStruct`` unless libpython is preloaded. This module finds the
library to preload, recognises that failure and checks an FMU in a real native host: a ten-line
C program that ``dlopen``s the binary as such an engine does.
"""

from __future__ import annotations

import os
import subprocess
import sysconfig
from dataclasses import dataclass
from pathlib import Path

from toolchain.atomic import write_atomically
from toolchain.cache import native_dir
from toolchain.compiler import CompilationError, compile_c

__all__ = ["libpython_path", "is_missing_python_symbol", "native_host_hint", "HostCheck", "check_native_host"]

_LOADER = r"""
#include <dlfcn.h>
#include <stdio.h>
int main(int argc, char **argv) {
    void *handle = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!handle) { printf("%s\n", dlerror()); return 3; }
    printf("loaded\n");
    return 0;
}
"""


def libpython_path() -> Path | None:
    """The shared libpython of this interpreter, or None for a statically linked Python."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    return path if path.exists() else None


def is_missing_python_symbol(message: str) -> bool:
    """Whether a loader error says Python's own symbols are missing from the process."""
    return "undefined symbol: _Py" in message or "undefined symbol: Py" in message


def native_host_hint() -> str:
    """How to run pythonfmu FMUs in a native engine, with this machine's paths."""
    library = libpython_path()
    preload = f"LD_PRELOAD={library}" if library else "LD_PRELOAD=<path to libpython3.X.so.1.0>"
    site = sysconfig.get_paths()["purelib"]
    return (
        "pythonfmu FMUs call into Python but their binary does not link libpython: a native (C or C++) host "
        f"must preload it, e.g. `{preload} ecos ...` or `{preload} cosim run ...`, and find numpy and "
        f"pythonfmu on its Python path (PYTHONPATH={site}). Python hosts (fmpy, ecospy, libcosimpy) need nothing."
    )


@dataclass
class HostCheck:
    """Outcome of loading an FMU's binary in a native process, plainly and with libpython preloaded."""

    fmu: Path
    binary: str | None
    plain: str
    preloaded: str | None

    @property
    def loads(self) -> bool:
        return self.plain == "loaded"

    @property
    def loads_with_preload(self) -> bool:
        return self.preloaded == "loaded"


def _loader() -> Path:
    """The compiled native test host, built once per source into the cache (beside the
    compiled pass's library), not into the temporary folder where it would stay behind."""
    import hashlib

    digest = hashlib.sha256(_LOADER.encode()).hexdigest()[:16]
    executable = native_dir() / f"load-fmu-binary-{digest}"
    if not executable.exists():
        source = executable.with_name(f"load-fmu-binary-{digest}.c")
        write_atomically(source, _LOADER)
        try:
            compile_c([source], executable, libraries=["-ldl"], what="the native test host")
        except CompilationError as error:
            raise RuntimeError(f"cannot build the native test host: {error}") from None
    return executable


def check_native_host(fmu: Path) -> HostCheck:
    """Load the FMU's binary for this platform in a native process (needs a C compiler).

    Raises
    ------
    RuntimeError
        Without a C compiler, or if the FMU has no binary for this platform.
    """
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    from cosim.fmi.archive import extract_archive
    loader = _loader()
    folder = extract_archive(Path(fmu), prefix="hopper-cosim-host-")
    try:
        # FMI 2 names the platform folder linux64, FMI 3 x86_64-linux.
        binaries = [path for name in (platform, platform_tuple)
                    for path in sorted((folder / "binaries" / name).glob(f"*{sharedLibraryExtension}"))]
        if not binaries:
            raise RuntimeError(f"{fmu}: no binary for {platform} (FMI 2) or {platform_tuple} (FMI 3)")
        binary = str(binaries[0])

        def load(environment: dict) -> str:
            run = subprocess.run([str(loader), binary], capture_output=True, text=True, env=environment)
            return run.stdout.strip() or run.stderr.strip() or f"exit code {run.returncode}"

        plain = load({k: v for k, v in os.environ.items() if k != "LD_PRELOAD"})
        preloaded = None
        library = libpython_path()
        if plain != "loaded" and library is not None:
            preloaded = load({**os.environ, "LD_PRELOAD": str(library)})
        return HostCheck(Path(fmu), Path(binary).name, plain, preloaded)
    finally:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)
