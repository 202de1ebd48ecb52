"""The system's C compiler and the FMI platform name of this machine, for the C builds."""

from __future__ import annotations

import os
import shutil

__all__ = ["c_compiler", "fmi_platform"]


def c_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if there is none."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def fmi_platform() -> tuple[str, str]:
    """fmpy's FMI 2 platform folder name (``linux64``) and shared-library extension (``.so``)."""
    from fmpy import platform, sharedLibraryExtension

    return platform, sharedLibraryExtension
