"""An FMU instantiated through fmpy's FMI 2 API, for the tests that drive one FMU by hand."""

from __future__ import annotations

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

__all__ = ["instantiate"]


def instantiate(path, name: str = "plant"):
    """``(fmu, value references by name, extraction folder)`` of the FMU at ``path``, instantiated
    as ``name`` with logging on; the caller frees the instance and removes the folder."""
    description = read_model_description(str(path))
    directory = extract(str(path))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(loggingOn=True)
    return fmu, {v.name: v.valueReference for v in description.modelVariables}, directory
