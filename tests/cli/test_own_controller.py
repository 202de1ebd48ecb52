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
    # Measured: 1.6e-4 rad and 0.081 mm; a chattering or unstable PD (gains too high for the
    # rotor's 3.4e-3 kg.m2 at 1 ms) leaves 0.07 rad and 12 mm.
    assert np.abs(hold["plantmotor_angle"]).max() < 1e-3  # rad: 0.023 mm of leg
    assert np.abs(hold["plantbody_height"] - passive["plantbody_height"]).max() < 0.3e-3  # m
    # Its parameters are start values like any other.
    assert main(["run", "drop", "--fmu", f"controller={hold_controller}", "--set", "controller.kp=200", "--set", "controller.kd=1.64",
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
    # A sampled law held over each step is first order; answering the spring at the mid-step
    # deflection cancels the first-order term of the hold: measured 1.98.
    assert 1.7 < shell["plant.body_height"] < 2.3
    assert main(["robustness", "--fmu", f"controller={hold_controller}", "--vary", "plant.body_mass=9:11", "--processes", "1",
                 "--out-dir", str(tmp_path / "box")]) == 0
    with open(tmp_path / "box" / "robustness.csv") as stream:
        shell_rows = list(csv.DictReader(stream))
    box = robustness_box(["force"], {"plant.body_mass": (9.0, 11.0)}, fmus={"controller": hold_controller})
    assert [r["controller"] for r in shell_rows] == [r["controller"] for r in box["rows"]] == ["controller=HoldController.fmu"] * 2
    assert [float(r["max_com_deviation_mm"]) for r in shell_rows] == [r["max_com_deviation_mm"] for r in box["rows"]]
    assert [r["survived"] for r in shell_rows] == ["1", "1"]
    direct = Master(system).run()
    assert np.abs(direct["plant.motor_angle"]).max() < 1e-3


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


def test_reproduce_judges_it_beside_ours_from_the_shell_and_from_python(hold_controller, build_env, tmp_path, capsys):
    import json

    from cosim import reproduce

    assert main(["reproduce", "--no-sweep", "--controller", "force", "--fmu", f"controller={hold_controller}",
                 "--out-dir", str(tmp_path / "shell")]) == 0
    out = capsys.readouterr().out
    assert "HoldController.fmu: co-sim h = 0.001 s" in out.splitlines()[-10]  # the console table's header: a column of its own
    data = json.loads((tmp_path / "shell" / "metrics.json").read_text())
    mine = data["claims"]["HoldController.fmu"]
    assert mine["reference"] == "not available for an external controller"
    # A controller that holds the motor is the passive hopper: undisturbed it is indistinguishable
    # from it (1), it rejects neither disturbance (3, 5), the passive claims (2, 4) hold, and it
    # shows neither shortcoming of a force loop (7a, 7b: the passive hopper keeps its height).
    verdicts = {claim["number"]: claim["holds"] for claim in mine["cosim"]}
    assert verdicts == {"1": True, "2": True, "3": False, "4": True, "5": False, "6": True, "7a": False, "7b": False}
    assert mine["cosim"][0]["values"]["max_deviation_mm"] < 0.3
    assert set(data["runs"]["drop/HoldController.fmu"]) == {"cosim"}
    assert "drop/HoldController.fmu" not in data["cosim_vs_reference"]
    assert data["settings"]["external"]["label"] == "HoldController.fmu"
    report = (tmp_path / "shell" / "report.md").read_text()
    assert "your controller HoldController.fmu" in report
    assert report.count("| not available for an external controller |") == 8  # its reference column, every claim
    assert "HoldController.fmu: not available for an external controller" in report
    # From Python: the same verdicts and numbers.
    python = reproduce(tmp_path / "python", fmus={"controller": hold_controller}, controllers=("force",), sweep=False)
    assert python["claims"]["HoldController.fmu"]["cosim"] == mine["cosim"]
    written = json.loads((tmp_path / "python" / "metrics.json").read_text())  # NaN written as null, as the shell's
    assert written["runs"]["soft/HoldController.fmu"] == data["runs"]["soft/HoldController.fmu"]


def test_reproduce_takes_a_hopper_system_and_names_what_another_lacks(hold_controller, build_env, oscillator_fmus,
                                                                      tmp_path, capsys):
    system = tmp_path / "mine.ssp"
    assert main(["export-ssp", "--fmu", f"controller={hold_controller}", "--output", str(system)]) == 0
    capsys.readouterr()
    assert main(["reproduce", "--no-sweep", "--controller", "force", "--system", str(system),
                 "--out-dir", str(tmp_path / "ssp")]) == 0
    assert "mine.ssp: co-sim h = 0.001 s" in capsys.readouterr().out
    # Not a hopper: each output the reproduction reads, named before any run; no folder made.
    oscillator = tmp_path / "oscillator.toml"
    oscillator.write_text(f'[experiment]\nstop = 1.0\nstep = 0.01\n\n[[components]]\nname = "a"\nfmu = "{oscillator_fmus["Mass"]}"\n\n'
                          f'[[components]]\nname = "b"\nfmu = "{oscillator_fmus["Coupler"]}"\n'
                          + "".join(f'\n[[connections]]\nfrom = "{a}"\nto = "{b}"\n'
                                    for a, b in (("a.x1", "b.x1"), ("a.v1", "b.v1"), ("b.F", "a.F"))))
    assert main(["reproduce", "--system", str(oscillator), "--out-dir", str(tmp_path / "osc")]) == 2
    err = capsys.readouterr().err
    assert f"--system {oscillator}: the system has no output plant.body_height, which the reproduction reads" in err
    assert "ground.ground_compliance" in err and not (tmp_path / "osc").exists()
    # A swap that is not a controller's has nothing to judge.
    assert main(["reproduce", "--fmu", f"ground={hold_controller}", "--out-dir", str(tmp_path / "g")]) == 2
    assert "swap the controller (--fmu controller=PATH)" in capsys.readouterr().err


@pytest.fixture(scope="module")
def c_hold_controller(tmp_path_factory) -> Path:
    """The C template, written by ``hopper-cosim template`` and built by its own script, as the page does."""
    import subprocess

    folder = tmp_path_factory.mktemp("own-c") / "hold-c"
    assert main(["template", "c-controller", "--out-dir", str(folder)]) == 0
    done = subprocess.run(["sh", str(folder / "build.sh")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return folder / "HoldControllerC.fmu"


def test_the_c_template_is_valid_and_computes_what_the_python_controller_computes(c_hold_controller, hold_controller, build_env,
                                                                                  tmp_path, capsys):
    assert main(["validate", str(c_hold_controller)]) == 0
    assert "no problems" in capsys.readouterr().out
    runs = {}
    for name, fmu in (("c", c_hold_controller), ("python", hold_controller)):
        system = prepare_system("drop", fmu_overrides=[f"controller={fmu}"])
        runs[name] = Master(system).run()
    # The same formulas in the same order: the same bits, not merely close.
    for column in ("controller.motor_torque", "plant.body_height", "plant.motor_angle"):
        assert np.array_equal(runs["c"][column], runs["python"][column]), column
    # It writes no file over one of the user's.
    assert main(["template", "c-controller", "--out-dir", str(c_hold_controller.parent)]) == 2
    assert "already holds build.sh, hold_controller.c, modelDescription.xml" in capsys.readouterr().err


def test_the_c_template_runs_in_a_c_host_without_python(c_hold_controller, tmp_path):
    from support.native import build_host, run_in_host

    done, columns = run_in_host(build_host(tmp_path), c_hold_controller, tmp_path)
    assert done.returncode == 0, done.stderr
    assert columns == ["motor_torque"] and len(done.stdout.splitlines()) == 1001


def test_the_c_template_through_every_study_from_the_shell_and_from_python(c_hold_controller, build_env, tmp_path, capsys):
    import json

    from cosim import reproduce

    fmu = f"controller={c_hold_controller}"
    assert main(["sweep", "soft", "--fmu", fmu, "--step-sizes", "4e-3", "2e-3", "1e-3", "--processes", "1",
                 "--out-dir", str(tmp_path / "steps")]) == 0
    with open(tmp_path / "steps" / "orders.csv") as stream:
        shell = {row["output"]: float(row["order_max"]) for row in csv.DictReader(stream)}
    study = step_size_study(prepare_system("soft", fmu_overrides=[fmu]), [4e-3, 2e-3, 1e-3])
    assert shell == {name: order["order_max"] for name, order in study["orders"].items()}
    assert 1.7 < shell["plant.body_height"] < 2.3  # as the Python controller's: the same law
    assert main(["robustness", "--fmu", fmu, "--vary", "plant.body_mass=9:11", "--processes", "1",
                 "--out-dir", str(tmp_path / "box")]) == 0
    with open(tmp_path / "box" / "robustness.csv") as stream:
        shell_rows = list(csv.DictReader(stream))
    box = robustness_box(["force"], {"plant.body_mass": (9.0, 11.0)}, fmus={"controller": c_hold_controller})
    assert [r["controller"] for r in shell_rows] == [r["controller"] for r in box["rows"]] == ["controller=HoldControllerC.fmu"] * 2
    assert [float(r["max_com_deviation_mm"]) for r in shell_rows] == [r["max_com_deviation_mm"] for r in box["rows"]]
    assert main(["reproduce", "--no-sweep", "--controller", "force", "--fmu", fmu, "--out-dir", str(tmp_path / "shell")]) == 0
    capsys.readouterr()
    shell_claims = json.loads((tmp_path / "shell" / "metrics.json").read_text())["claims"]["HoldControllerC.fmu"]
    python = reproduce(tmp_path / "python", fmus={"controller": c_hold_controller}, controllers=("force",), sweep=False)
    assert python["claims"]["HoldControllerC.fmu"]["cosim"] == shell_claims["cosim"]
    assert [c["holds"] for c in shell_claims["cosim"]] == [True, True, False, True, False, True, False, False]


def test_robustness_targets_gives_it_a_column_beside_ours_and_takes_its_system(hold_controller, build_env, tmp_path, capsys):
    import json

    def entries(folder):
        payload = json.loads((tmp_path / folder / "targets.json").read_text())
        return payload["controllers"], {e["controller"]: e for e in payload["entries"]}

    common = ["--rows", "1", "--step-size", "1e-3", "--processes", "1"]
    assert main(["robustness-targets", "--controller", "force", *common, "--out-dir", str(tmp_path / "ours")]) == 0
    assert main(["robustness-targets", "--controller", "force", "--fmu", f"controller={hold_controller}", *common,
                 "--out-dir", str(tmp_path / "both")]) == 0
    names, both = entries("both")
    assert names == ["force", "HoldController.fmu"]
    assert both["force"] == entries("ours")[1]["force"]  # ours judged as without it
    mine = both["HoldController.fmu"]
    # Holding the motor: the passive gait undisturbed (0.071 mm measured), the drop not rejected.
    assert mine["undisturbed_mm"] < 0.3 and mine["drop_mm"] > 50 and not mine["met"]
    assert "| HoldController.fmu |" in (tmp_path / "both" / "targets.md").read_text()
    # Its own system, an SSP with the controller in it: the same runs, named by the file.
    system = tmp_path / "mine.ssp"
    assert main(["export-ssp", "--fmu", f"controller={hold_controller}", "--output", str(system)]) == 0
    assert main(["robustness-targets", "--system", str(system), *common, "--out-dir", str(tmp_path / "ssp")]) == 0
    capsys.readouterr()
    names, ssp = entries("ssp")
    assert names == ["mine.ssp"]
    assert {k: v for k, v in ssp["mine.ssp"].items() if k != "controller"} == {k: v for k, v in mine.items() if k != "controller"}
    # A TOML system naming the FMU by its path here: packed into an SSP for the workers.
    shipped = (Path(__file__).resolve().parents[2] / "cosim" / "system" / "shipped" / "force.toml").read_text()
    (tmp_path / "mine.toml").write_text(shipped.replace('fmu = "builtin:ForceController"', f'fmu = "{hold_controller}"'))
    assert main(["robustness-targets", "--system", str(tmp_path / "mine.toml"), *common, "--out-dir", str(tmp_path / "toml")]) == 0
    capsys.readouterr()
    assert entries("toml")[1]["mine.toml"]["undisturbed_mm"] == mine["undisturbed_mm"]
