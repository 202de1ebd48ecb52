"""The plant FMU simulated alone with fmpy, as a newcomer runs it: with the motor free and no
controller it falls through the ground, and it says so once in its log and, before any run,
in its documentation.

Each run is fmpy's ``simulate_fmu`` with logging on, in a Python process of its own that ends
with ``os._exit`` once its results are printed. Two faults of pythonfmu 0.7's library are kept
out that way. In one process, a Python logger given for HopperPlant.fmu and a container FMU
simulated after it end the process with SIGSEGV. And its exit-time destructor can abort a
process that loaded it ("corrupted double-linked list", seen with ``fmpy simulate`` on CPython
3.11.2; cosim/cli/__init__.py says more).
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

_SIMULATE = """
import json, os, sys
from fmpy import simulate_fmu
said = []
start = json.loads(sys.argv[2])
result = simulate_fmu(sys.argv[1], debug_logging=True, start_values=start,
                      logger=lambda *call: said.append(call[-1].decode() if isinstance(call[-1], bytes) else str(call[-1])))
print(json.dumps({"said": said, "lowest": float(result["body_height"].min())}), flush=True)
os._exit(0)
"""


def _simulate(fmu: Path, **start) -> tuple[list[str], float]:
    """The log lines about the ground, and the lowest body height [m], of fmpy's run of ``fmu``."""
    done = subprocess.run([sys.executable, "-c", _SIMULATE, str(fmu), json.dumps(start)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.splitlines()[-1])
    return [line for line in found["said"] if "below the ground" in line], found["lowest"]


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_plant_alone_warns_once_when_the_body_goes_below_the_ground(name, built_fmus):
    fmu = built_fmus[name]
    below, lowest = _simulate(fmu)
    assert lowest < -1.0  # fell through: nothing holds the leg
    assert len(below) == 1 and "needs motor_torque from a controller (or motor_locked = true)" in below[0], below
    # The passive hopper (the motor locked) never goes there, and says nothing.
    below, lowest = _simulate(fmu, motor_locked=True)
    assert below == [] and lowest > 0.0
    with zipfile.ZipFile(fmu) as archive:
        page = archive.read("documentation/index.html").decode()
    assert "Simulated alone, the plant falls through the ground" in page and "motor_locked = true" in page
