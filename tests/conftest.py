"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Fresh FMUs built from the working tree: ``{"HopperPlant": path, ...}``."""
    from fmus.build import build_fmus

    out = tmp_path_factory.mktemp("fmus")
    return {path.stem: path for path in build_fmus(out)}


@pytest.fixture(scope="session")
def misbehaving_fmu(tmp_path_factory) -> Path:
    """A pythonfmu FMU that fails on purpose (see tests/fmu_sources/misbehaving_slave.py)."""
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("misbehaving")
    return Path(FmuBuilder.build_FMU(Path(__file__).parent / "fmu_sources" / "misbehaving_slave.py", dest=out))
