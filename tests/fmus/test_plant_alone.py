"""The plant FMU simulated alone with fmpy's command, as a newcomer runs it: with the motor free
and no controller it falls through the ground, and it says so once in its log and, before any
run, in its documentation.

The runs go through ``fmpy simulate`` in a process of its own, as the user typed it. (In this
process, a Python logger given to ``fmpy.simulate_fmu`` for HopperPlant.fmu and a container FMU
simulated after it end the process with SIGSEGV: a fault of the hosts' shared libraries, kept
apart from this test.)
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest


def _fmpy(fmu: Path, folder: Path, *options: str) -> tuple[list[str], np.ndarray]:
    """``fmpy simulate FMU --debug-logging``: the log lines about the ground, and the body heights."""
    fmpy = shutil.which("fmpy", path=str(Path(sys.executable).parent)) or "fmpy"
    out = folder / f"{fmu.stem}-{len(options)}.csv"
    done = subprocess.run([fmpy, "simulate", str(fmu), "--debug-logging", *options, "--output-file", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    rows = np.genfromtxt(out, delimiter=",", names=True)
    return [line for line in (done.stdout + done.stderr).splitlines() if "below the ground" in line], rows["body_height"]


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_plant_alone_warns_once_when_the_body_goes_below_the_ground(name, built_fmus, tmp_path):
    fmu = built_fmus[name]
    below, heights = _fmpy(fmu, tmp_path)
    assert heights.min() < -1.0  # fell through: nothing holds the leg
    assert len(below) == 1 and "needs motor_torque from a controller (or motor_locked = true)" in below[0], below
    # The passive hopper (the motor locked) never goes there, and says nothing.
    below, heights = _fmpy(fmu, tmp_path, "--start-values", "motor_locked", "true")
    assert below == [] and heights.min() > 0.0
    with zipfile.ZipFile(fmu) as archive:
        page = archive.read("documentation/index.html").decode()
    assert "Simulated alone, the plant falls through the ground" in page and "motor_locked = true" in page
