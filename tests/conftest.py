"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Fresh FMUs built from the working tree: ``{"HopperPlant": path, ...}``."""
    from fmus.build import build_fmus

    out = tmp_path_factory.mktemp("fmus")
    return {path.stem: path for path in build_fmus(out)}
