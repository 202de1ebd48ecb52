"""A connection between variables of different units runs when it converts them, and only then:
a factor alone, an offset alone or both are a conversion; neither is refused with the advice to
give one."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.cli import main
from cosim.result import load_result

FORCE = (Path(__file__).resolve().parents[2] / "cosim/system/shipped/force.toml").read_text()
DEFLECTION = 'from = "plant.spring_deflection"\nto = "controller.spring_deflection"'


@pytest.fixture(autouse=True)
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def _system(tmp_path, conversion: str) -> str:
    """The force system with the controller's deflection fed from the spring force [N] instead."""
    assert DEFLECTION in FORCE
    path = tmp_path / "from_force.toml"
    path.write_text(FORCE.replace(DEFLECTION, 'from = "plant.spring_force"\nto = "controller.spring_deflection"' + conversion))
    return str(path)


@pytest.mark.parametrize("conversion", ["\nfactor = 1e-4", "\nfactor = 1e-4\noffset = 0.0", "\noffset = 1e-6"])
def test_a_factor_or_an_offset_converts_the_unit(tmp_path, conversion):
    out = tmp_path / "run.csv"
    assert main(["run", "drop", "--system", _system(tmp_path, conversion), "--stop-time", "0.3", "--output", str(out)]) == 0
    assert load_result(out).time[-1] == pytest.approx(0.3)


def test_without_a_conversion_the_advice_is_to_give_one(tmp_path, capsys):
    assert main(["run", "drop", "--system", _system(tmp_path, ""), "--stop-time", "0.3", "--output", str(tmp_path / "x.csv")]) == 2
    assert "unit N does not match m; give factor/offset to convert" in capsys.readouterr().err


def test_a_force_scaled_to_a_deflection_is_the_deflection(tmp_path):
    """F * 1e-4 at 10 kN/m is the deflection: the run is the shipped one's to round-off."""
    scaled, shipped = tmp_path / "scaled.csv", tmp_path / "shipped.csv"
    assert main(["run", "drop", "--system", _system(tmp_path, "\nfactor = 1e-4"), "--stop-time", "0.3", "--output", str(scaled)]) == 0
    assert main(["run", "drop", "--stop-time", "0.3", "--output", str(shipped)]) == 0
    a, b = load_result(scaled), load_result(shipped)
    assert abs(a["plant.body_height"] - b["plant.body_height"]).max() < 1e-9
