"""The per-user cache folder where runs keep what they build: FMUs, and compiled helpers."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "native_dir"]


def cache_dir() -> Path:
    """Where the runs keep the FMUs they build: ``$HOPPER_COSIM_BUILD_DIR``, else
    ``$XDG_CACHE_HOME/hopper-cosim/fmus`` (``~/.cache/...``).

    The same for every kind of install (a checkout, an editable or a plain install), so a
    command never depends on where the package happens to sit. ``hopper-cosim build`` writes
    FMUs for other tools to a folder of the user's instead (``./build/fmus`` by default).
    """
    configured = os.environ.get("HOPPER_COSIM_BUILD_DIR")
    if configured:
        return Path(configured).expanduser()
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "hopper-cosim" / "fmus"


def native_dir() -> Path:
    """The folder of compiled helpers (the master's compiled pass, the native host's loader),
    beside the cached FMUs."""
    return cache_dir() / "native"
