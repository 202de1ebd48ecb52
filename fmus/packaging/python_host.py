"""What a Python FMU carries so that native hosts can run it: our loader as its binary, the
record of the CPython it was built with, and a page on what it needs.

pythonfmu's library (moved to ``binaries/<platform>/pythonfmu/<model>.so``) calls into Python
without linking libpython, so a native host (the ecos command line, the FMU Compliance Checker)
cannot load it. ``fmus/c/python_loader.c``, compiled as ``binaries/<platform>/<model>.so``,
brings that CPython in first (see its header), configured from ``resources/python-host.txt``.
"""

from __future__ import annotations

import os
import sys
import sysconfig
import tempfile
from pathlib import Path

from toolchain.compiler import compile_c

__all__ = ["libpython", "LOADER_PLATFORM", "LOADER_SOURCE", "RECORD_ENTRY", "DOCUMENTATION_ENTRY", "host_record", "loader_entries"]

# The platform the loader is built for; elsewhere the FMU keeps pythonfmu's binary as it is.
LOADER_PLATFORM = "linux64"
RECORD_ENTRY = "resources/python-host.txt"
# The loader's source (fmus/c; named here, not taken from fmus.packaging.specs, whose digest uses this module).
LOADER_SOURCE = Path(__file__).resolve().parents[1] / "c" / "python_loader.c"
DOCUMENTATION_ENTRY = "documentation/index.html"


def libpython() -> tuple[str, str]:
    """The absolute path of this CPython's shared library ("" for a static build) and its soname."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    if not soname.endswith(".so") and ".so." not in soname:  # a static build names its archive here
        soname = f"libpython{version}.so.1.0"
    folder = sysconfig.get_config_var("LIBDIR") or ""
    path = os.path.join(folder, soname)
    return (path if sysconfig.get_config_var("Py_ENABLE_SHARED") and os.path.exists(path) else ""), soname


def _package_folder(name: str) -> str:
    """The folder the package ``name`` is imported from here (its parent: a site-packages)."""
    import importlib.util

    found = importlib.util.find_spec(name)
    if found is None or not found.submodule_search_locations:
        raise RuntimeError(f"the FMU needs the Python package {name}, which this Python cannot import")
    return str(Path(next(iter(found.submodule_search_locations))).parent)


def host_record(needs: tuple[str, ...]) -> str:
    """``resources/python-host.txt``: the CPython library, its version and home, and the
    packages the FMU needs besides its resources with the folders they were found in."""
    library, soname = libpython()
    paths = list(dict.fromkeys(_package_folder(name) for name in needs))
    lines = [f"library={library}", f"soname={soname}", f"version={sys.version_info.major}.{sys.version_info.minor}",
             f"home={sys.base_prefix}", f"modules={','.join(needs)}", f"paths={':'.join(paths)}"]
    return "\n".join(lines) + "\n"


def _documentation(model: str, record: str, needs: tuple[str, ...]) -> str:
    values = dict(line.split("=", 1) for line in record.splitlines())
    version = values["version"]
    needed = (f"<li>the Python package{'s' if len(needs) > 1 else ''} {', '.join(needs)} for that Python "
              f"(found at build time in <code>{values['paths']}</code>)</li>") if needs else ""
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{model}: what it needs</title></head><body>
<h1>{model}</h1>
<p>An FMI 2.0 co-simulation FMU of hopper-cosim, written in Python and exported with pythonfmu.
It runs Python code, so the host process needs:</p>
<ul>
<li>CPython {version} with its shared library (<code>{values['soname']}</code>); recorded at build time:
<code>{values['library'] or '(a static build: found on the library path)'}</code>, home <code>{values['home']}</code></li>
{needed}
</ul>
<p>Everything else (the model, the physics package it wraps, pythonfmu's Python part) is in <code>resources/</code>.</p>
<p>In a Python host (fmpy, hopper-cosim) the FMU uses the host's interpreter. In a native host (C or C++) its
binary for {LOADER_PLATFORM} loads the recorded CPython itself; nothing needs to be set. Otherwise set:</p>
<ul>
<li><code>HOPPER_COSIM_LIBPYTHON</code>: the path of a libpython{version}.so to use instead</li>
<li><code>HOPPER_COSIM_PYTHONHOME</code>: that Python's prefix (<code>sys.base_prefix</code>)</li>
<li><code>HOPPER_COSIM_PYTHONPATH</code>: more folders for its module search path, colon-separated</li>
</ul>
<p>When something is missing, <code>fmi2Instantiate</code> returns NULL after logging the reason and what to set.</p>
</body></html>
"""


def loader_entries(model: str, needs: tuple[str, ...]) -> dict[str, bytes]:
    """The archive entries our loader adds to a pythonfmu FMU: the compiled loader as the
    FMU's binary, the record and the documentation page.

    Raises
    ------
    CompilationError
        Without a C compiler, or when the loader does not compile.
    """
    import fmpy

    record = host_record(needs)
    headers = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory(prefix="hopper-loader-") as scratch:
        library = compile_c([LOADER_SOURCE], Path(scratch) / f"{model}.so",
                            ["-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", f"-I{headers}", f"-DMODEL_IDENTIFIER={model}"],
                            ["-ldl", "-lpthread"], what=f"the Python loader of {model}")
        binary = library.read_bytes()
    return {f"binaries/{LOADER_PLATFORM}/{model}.so": binary, RECORD_ENTRY: record.encode(),
            DOCUMENTATION_ENTRY: _documentation(model, record, needs).encode()}
