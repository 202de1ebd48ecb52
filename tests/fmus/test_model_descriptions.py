"""Every Python FMU's model description against the variable table it was built from: for each
variable its causality, type, variability, unit and start value.

The table (each adapter's ``VARIABLES``) is what the adapter author wrote; the unit is read here
from the end of each description with a pattern of this test's own, not the build's."""

from __future__ import annotations

import importlib
import re

import pytest
from fmpy import read_model_description

ADAPTERS = {"HopperPlant": "hopper_plant_fmu", "Ground": "ground_fmu", "ForceController": "force_controller_fmu",
            "PredictiveController": "predictive_controller_fmu", "AdaptiveController": "adaptive_controller_fmu",
            "Sensors": "sensors_fmu", "ForceControllerC": "force_controller_fmu"}
_UNIT_AT_END = re.compile(r"\[([^\]]+)\]$")


def _variability(var) -> str:
    if var.causality == "parameter":
        return "fixed"
    return "continuous" if var.type == "Real" else "discrete"


@pytest.mark.parametrize("name", list(ADAPTERS))
def test_the_description_is_the_table(built_fmus, name):
    table = importlib.import_module(f"fmus.adapters.{ADAPTERS[name]}").VARIABLES
    described = {v.name: v for v in read_model_description(str(built_fmus[name])).modelVariables}
    assert set(described) == {var.name for var in table}
    for var in table:
        got = described[var.name]
        assert (got.causality, got.type, got.variability) == (var.causality, var.type, _variability(var)), var.name
        unit = _UNIT_AT_END.search(var.description.strip())
        expected_unit = unit.group(1) if unit and var.type == "Real" and unit.group(1) != "1" else None
        assert (got.unit or None) == expected_unit or (expected_unit is None and got.unit in (None, "1")), (var.name, got.unit)
        if var.causality in ("parameter", "input"):
            start = {"Real": float, "Integer": int, "Boolean": lambda v: v in (True, "true", "1", 1), "String": str}[var.type](got.start)
            assert start == var.start, (var.name, got.start, var.start)


def test_the_plant_says_what_its_body_height_and_its_lock_are(built_fmus):
    """The two a user reads first: the body height in metres, an output; the lock a parameter."""
    described = {v.name: v for v in read_model_description(str(built_fmus["HopperPlant"])).modelVariables}
    assert (described["body_height"].causality, described["body_height"].unit) == ("output", "m")
    assert (described["motor_locked"].causality, described["motor_locked"].type) == ("parameter", "Boolean")
