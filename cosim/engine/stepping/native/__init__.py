"""Compiled parts of the master: C sources built by the system's C compiler at first use.

The library is a plain shared object loaded with ctypes (no Python headers needed), cached
next to the built FMUs under a name that carries the digest of its source, so a changed source
is rebuilt and concurrent worker processes never see a half-written file. Without a compiler,
or with ``HOPPER_COSIM_COMPILED_PASS=0``, :func:`load` returns None and the master keeps its
Python pass (same results, slower).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
from pathlib import Path

from toolchain.cache import native_dir
from toolchain.compiler import compile_c

__all__ = ["DISABLE_VARIABLE", "SOURCE", "load", "unavailable_reason"]

SOURCE = Path(__file__).with_name("gauss_seidel.c")
DISABLE_VARIABLE = "HOPPER_COSIM_COMPILED_PASS"

_loaded: dict[str, ctypes.CDLL | None] = {}
_reasons: dict[str, str] = {}


def _library_path() -> Path:
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    # The machine type in the name: a home folder shared by different machines keeps one each.
    return native_dir() / f"{SOURCE.stem}-{platform.system()}-{platform.machine()}-{digest}.so"


def _compile(target: Path) -> None:
    """Compile :data:`SOURCE` into ``target`` atomically.

    ``-ffp-contract=off`` keeps ``value * factor + offset`` two roundings, as in Python, so the
    compiled pass gives bit-identical results.
    """
    compile_c([SOURCE], target, ["-shared", "-fPIC", "-O2", "-std=c99", "-ffp-contract=off", "-Wall", "-Wextra"], ["-lm"],
              what=SOURCE.name)


def load(name: str = "hc_run") -> ctypes.CDLL | None:
    """The compiled library, building it when missing; None when it cannot be had.

    Parameters
    ----------
    name : str
        A function the library must export (a check that the file is the right one).
    """
    if os.environ.get(DISABLE_VARIABLE, "1").strip().lower() in ("0", "no", "off", "false"):
        _reasons["disabled"] = f"{DISABLE_VARIABLE}={os.environ[DISABLE_VARIABLE]}"
        return None
    _reasons.pop("disabled", None)
    key = str(SOURCE)
    if key in _loaded:
        return _loaded[key]
    library = None
    try:
        path = _library_path()
        if not path.exists():
            _compile(path)
        library = ctypes.CDLL(str(path))
        getattr(library, name)
    except (OSError, RuntimeError, AttributeError) as error:
        _reasons[key] = str(error)
        library = None
    _loaded[key] = library
    return library


def unavailable_reason() -> str | None:
    """Why :func:`load` returned None, if it did."""
    return _reasons.get("disabled") or _reasons.get(str(SOURCE))
