"""What this CPython is, for the FMUs built with it: its shared library and where the packages
an FMU needs are installed (what python_host records and self_contained carries)."""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

__all__ = ["libpython", "package_folder"]


def libpython() -> tuple[str, str]:
    """The absolute path of this CPython's shared library ("" for a static build) and its soname."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    if not soname.endswith(".so") and ".so." not in soname:  # a static build names its archive here
        soname = f"libpython{version}.so.1.0"
    folder = sysconfig.get_config_var("LIBDIR") or ""
    path = os.path.join(folder, soname)
    return (path if sysconfig.get_config_var("Py_ENABLE_SHARED") and os.path.exists(path) else ""), soname


def package_folder(name: str) -> str:
    """The folder the package ``name`` is imported from here (its parent: a site-packages)."""
    import importlib.util

    found = importlib.util.find_spec(name)
    if found is None or not found.submodule_search_locations:
        raise RuntimeError(f"the FMU needs the Python package {name}, which this Python cannot import")
    return str(Path(next(iter(found.submodule_search_locations))).parent)
