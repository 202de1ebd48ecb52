"""The plant FMU simulated alone, as ``fmpy simulate`` runs it: with the motor free and no
controller it falls through the ground, and it says so once in its log and, before any run,
in its documentation."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import simulate_fmu


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_plant_alone_warns_once_when_the_body_goes_below_the_ground(name, built_fmus):
    fmu = built_fmus[name]

    def run(**options) -> tuple[list[str], float]:
        said = []
        result = simulate_fmu(str(fmu), debug_logging=True, logger=lambda *call: said.append(_text(call[-1])), **options)
        return [m for m in said if "below the ground" in m], float(result["body_height"].min())

    below, lowest = run()
    assert lowest < -1.0  # fell through: nothing holds the leg
    assert len(below) == 1 and "needs motor_torque from a controller (or motor_locked = true)" in below[0], below
    # The passive hopper (the motor locked) never goes there, and says nothing.
    assert run(start_values={"motor_locked": True})[0] == []
    with zipfile.ZipFile(fmu) as archive:
        page = archive.read("documentation/index.html").decode()
    assert "Simulated alone, the plant falls through the ground" in page and "motor_locked = true" in page


def _text(message) -> str:
    return message.decode() if isinstance(message, bytes) else str(message)
