"""``hopper-cosim reference`` and ``scenarios``: files, numbers, exit codes."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller import NominalHopper
from cosim.cli import main

T = NominalHopper().period


def read_csv(path):
    with open(path) as stream:
        header = stream.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def test_drop_passive_csv_has_the_thesis_numbers(tmp_path, capsys):
    path = tmp_path / "drop.csv"
    assert main(["reference", "drop", "--controller", "passive", "--output", str(path)]) == 0
    assert "wrote" in capsys.readouterr().out
    columns = read_csv(path)
    assert list(columns)[0] == "time"
    assert {"plant.body_height", "plant.spring_force", "ground.ground_height"} <= set(columns)
    t = columns["time"]
    assert np.diff(t).max() <= 5e-4 + 1e-12
    force, height = columns["plant.spring_force"], columns["plant.body_height"]
    second_hop = (t > T) & (t < 2 * T + 0.1)
    assert force[second_hop].max() == pytest.approx(607.8, abs=0.05)
    # Apexes: t = 0 (release), T, and the third after the drop hop, 67.7 ms late.
    third = (t > 2 * T - 0.05) & (t < 2 * T + 0.15)
    apex_time = t[third][np.argmax(height[third])]
    assert 1e3 * (apex_time - 2 * T) == pytest.approx(67.7, abs=0.05)


def test_force_csv_has_controller_columns(tmp_path):
    path = tmp_path / "soft.csv"
    assert main(["reference", "soft", "--controller", "force", "--stop-time", "0.3",
                 "--set", "controller.force_kp=80", "--output", str(path)]) == 0
    columns = read_csv(path)
    assert {"controller.motor_torque", "controller.desired_force", "controller.mode"} <= set(columns)
    assert columns["time"][-1] == pytest.approx(0.3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["reference", "dorp", "--output", "x.csv"], "did you mean 'drop'"),
        (["reference", "drop", "--set", "controller.force_kp=-1", "--output", "x.csv"], "force_kp must be >= 0"),
        (["reference", "drop", "--controller", "pasive", "--output", "x.csv"], "did you mean 'passive'"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    argv = [a if a != "x.csv" else str(tmp_path / "x.csv") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "x.csv").exists()


def test_non_positive_stop_time_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["reference", "drop", "--stop-time", "-1", "--output", str(tmp_path / "x.csv")])
    assert exit_info.value.code == 2
    assert "stop-time" in capsys.readouterr().err


def test_console_script_is_installed(tmp_path):
    # The script sits beside the interpreter that runs the tests (a venv's bin/).
    beside = Path(sys.executable).with_name("hopper-cosim")
    executable = str(beside) if beside.exists() else shutil.which("hopper-cosim")
    assert executable, "hopper-cosim is not on PATH: install the package (pip install .)"
    out = subprocess.run([executable, "reference", "undisturbed", "--controller", "passive", "--stop-time", "0.2",
                          "--output", str(tmp_path / "u.csv")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "u.csv").exists()
