"""The system's C compiler, and compiling into a file whole or not at all.

Three things are compiled at run time: the C controller FMUs' libraries
(:mod:`fmus.packaging.c_fmu`), the master's compiled pass
(:mod:`cosim.engine.stepping.native`) and the native host check's loader
(:mod:`cosim.fmi.hosting`). All go through :func:`compile_c`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from toolchain.atomic import temporary_name

__all__ = ["CompilationError", "c_compiler", "compile_c"]


class CompilationError(RuntimeError):
    """No C compiler, or the compiler refused the sources (the message has its command and output)."""


def c_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if there is none."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def compile_c(sources: Sequence[str | os.PathLike], target: str | os.PathLike, flags: Sequence[str] = (),
              libraries: Sequence[str] = (), what: str | None = None) -> Path:
    """Compile ``sources`` into ``target`` (an executable, or a shared library with
    ``-shared -fPIC`` among ``flags``), whole or not at all.

    The compiler writes to a temporary name beside ``target`` that is renamed at the end, so a
    concurrent process never loads half a library; when compilation fails, whatever the compiler
    left under that name is removed and ``target`` is untouched.

    Parameters
    ----------
    sources : sequence of path
        C files (and anything else the compiler takes on its command line).
    target : path
        The file to make; its folder is created.
    flags : sequence of str
        Options before the sources (``-O2``, ``-I...``).
    libraries : sequence of str
        Options after the sources (``-lm``, ``-ldl``).
    what : str, optional
        What is being built, for the messages (default: the target's name).

    Raises
    ------
    CompilationError
        Without a C compiler, or when the compiler fails (its command and output in the message).
    """
    target = Path(target)
    what = what or target.name
    compiler = c_compiler()
    if compiler is None:
        raise CompilationError(f"no C compiler found to build {what} (set CC, or install gcc)")
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = temporary_name(target)
    command = [compiler, *flags, *map(str, sources), "-o", str(partial), *libraries]
    try:
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise CompilationError(f"compiling {what} failed:\n{' '.join(command)}\n{done.stderr.strip()}")
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return target
