"""A controller of the user's own, written from docs/own-controller.md alone: the page's
pythonfmu source, built by pythonfmu's builder, swapped in by ``--fmu`` through run, the
step-size study and robustness, from the shell's words and from Python. A swapped FMU whose
names do not match the connections is one message before any run."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from cosim import Master, prepare_system, robustness_box, step_size_study
from cosim.cli import main

PAGE = Path(__file__).resolve().parents[2] / "docs" / "own-controller.md"


def page_source(name: str) -> str:
    """The page's python block that names ``name`` in its first line."""
    blocks = re.findall(r"^```python\n(.*?)^```", PAGE.read_text(), flags=re.S | re.M)
    return next(block for block in blocks if block.startswith(f"# {name}\n"))


@pytest.fixture(scope="module")
def hold_controller(tmp_path_factory) -> Path:
    from pythonfmu import FmuBuilder

    folder = tmp_path_factory.mktemp("own")
    (folder / "hold_controller.py").write_text(page_source("hold_controller.py"))
    return Path(FmuBuilder.build_FMU(folder / "hold_controller.py", dest=folder))


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def test_validate_warns_and_accepts_the_pages_controller(hold_controller, capsys):
    assert main(["validate", str(hold_controller)]) == 0
    out = capsys.readouterr().out
    assert "warning: ModelStructure/InitialUnknowns" in out and "no errors; 1 warning(s)" in out


def test_run_holds_the_motor_and_keeps_the_passive_gait(hold_controller, build_env, tmp_path, capsys):
    # What the page says it does: the motor about still, the body near the passive hopper's.
    assert main(["run", "drop", "--fmu", f"controller={hold_controller}", "--output", str(tmp_path / "hold.csv")]) == 0
    assert main(["run", "drop", "--controller", "passive", "--output", str(tmp_path / "passive.csv")]) == 0
    capsys.readouterr()
    hold = np.genfromtxt(tmp_path / "hold.csv", delimiter=",", names=True)
    passive = np.genfromtxt(tmp_path / "passive.csv", delimiter=",", names=True)
    assert np.abs(hold["plantmotor_angle"]).max() < 0.1  # rad: 2.3 mm of leg
    assert np.abs(hold["plantbody_height"] - passive["plantbody_height"]).max() < 0.015  # m
    # Its parameters are start values like any other.
    assert main(["run", "drop", "--fmu", f"controller={hold_controller}", "--set", "controller.kp=20000",
                 "--output", str(tmp_path / "stiffer.csv")]) == 0
    stiffer = np.genfromtxt(tmp_path / "stiffer.csv", delimiter=",", names=True)
    assert np.abs(stiffer["plantmotor_angle"]).max() < np.abs(hold["plantmotor_angle"]).max()


def test_the_studies_take_it_from_the_shell_and_from_python(hold_controller, build_env, tmp_path, capsys):
    assert main(["sweep", "soft", "--fmu", f"controller={hold_controller}", "--step-sizes", "4e-3", "2e-3", "1e-3",
                 "--processes", "1", "--out-dir", str(tmp_path / "steps")]) == 0
    with open(tmp_path / "steps" / "orders.csv") as stream:
        shell = {row["output"]: float(row["order_max"]) for row in csv.DictReader(stream)}
    system = prepare_system("soft", fmu_overrides=[f"controller={hold_controller}"])
    study = step_size_study(system, [4e-3, 2e-3, 1e-3])
    # One study, two doors: the same numbers.
    assert shell == {name: order["order_max"] for name, order in study["orders"].items()}
    assert 0.6 < shell["plant.body_height"] < 1.4  # a sampled law held over each step: about first order
    assert main(["robustness", "--fmu", f"controller={hold_controller}", "--vary", "plant.body_mass=9:11", "--processes", "1",
                 "--out-dir", str(tmp_path / "box")]) == 0
    with open(tmp_path / "box" / "robustness.csv") as stream:
        shell_rows = list(csv.DictReader(stream))
    box = robustness_box(["force"], {"plant.body_mass": (9.0, 11.0)}, fmus={"controller": hold_controller})
    assert [r["controller"] for r in shell_rows] == [r["controller"] for r in box["rows"]] == ["controller=HoldController.fmu"] * 2
    assert [float(r["max_com_deviation_mm"]) for r in shell_rows] == [r["max_com_deviation_mm"] for r in box["rows"]]
    assert [r["survived"] for r in shell_rows] == ["1", "1"]
    direct = Master(system).run()
    assert np.abs(direct["plant.motor_angle"]).max() < 0.1


def test_a_swapped_fmu_with_other_names_is_one_message_naming_each_with_the_nearest(build_env, tmp_path, capsys):
    from pythonfmu import FmuBuilder

    source = page_source("hold_controller.py").replace('"motor_angle", "motor_velocity"', '"motor_angl", "motor_speed"').replace(
        "self.motor_angle = self.motor_velocity", "self.motor_angl = self.motor_speed").replace(
        "self.kp * self.motor_angle - self.kd * self.motor_velocity", "self.kp * self.motor_angl - self.kd * self.motor_speed")
    (tmp_path / "hold_controller.py").write_text(source)
    odd = Path(FmuBuilder.build_FMU(tmp_path / "hold_controller.py", dest=tmp_path / "odd"))
    for command in (["run", "drop", "--output", str(tmp_path / "x.csv")],
                    ["sweep", "drop", "--step-sizes", "2e-3", "1e-3", "--out-dir", str(tmp_path / "s")],
                    ["sweep", "drop", "--grid", "plant.body_mass=10,11", "--out-dir", str(tmp_path / "g")]):
        assert main([*command, "--fmu", f"controller={odd}"]) == 2
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if line.startswith("hopper-cosim: error:")]
        assert len(lines) == 1, err
        assert (f"--fmu controller={odd}: the FMU has no variable of 2 name(s) the system connects to controller: "
                "motor_angle (did you mean 'motor_angl'?), motor_velocity;") in lines[0]
        assert "its inputs are spring_deflection, spring_deflection_rate, motor_angl, motor_speed" in lines[0]
        assert not (tmp_path / "x.csv").exists() and not (tmp_path / "s" / "sensitivity.csv").exists()
