"""Freeing a saved FMU state sets the caller's pointer to NULL, as FMI 2.0 (fmi2FreeFMUstate)
and FMI 3.0 (fmi3FreeFMUState) say: for our Python FMUs, whose loader forwards to pythonfmu
(which leaves it), as for our C FMUs."""

from __future__ import annotations

import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


@pytest.mark.parametrize("name", ["ForceController", "ForceController3", "HopperPlant", "HopperPlant3", "ForceControllerC",
                                  "ForceControllerC3"])
def test_a_freed_state_is_null(name, built_fmus):
    fmu = str(built_fmus[name])
    description = read_model_description(fmu)
    folder = extract(fmu)
    try:
        kind = FMU3Slave if description.fmiVersion == "3.0" else FMU2Slave
        slave = kind(guid=description.guid, unzipDirectory=folder, modelIdentifier=description.coSimulation.modelIdentifier,
                     instanceName=name)
        slave.instantiate()
        try:
            if kind is FMU2Slave:
                slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            state = slave.getFMUState()  # fmpy spells it so for both versions
            assert state.value is not None
            slave.freeFMUState(state)
            assert state.value is None  # the standard: *FMUstate = NULL
        finally:
            slave.terminate()
            slave.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
