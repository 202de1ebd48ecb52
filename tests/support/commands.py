"""The installed console scripts, as subprocess tests call them."""

from __future__ import annotations

import sys
from pathlib import Path


def console(name: str = "hopper-cosim") -> str:
    """The script ``name`` beside the interpreter running the tests (a venv's ``bin/``), else the bare name."""
    beside = Path(sys.executable).with_name(name)
    return str(beside) if beside.exists() else name
