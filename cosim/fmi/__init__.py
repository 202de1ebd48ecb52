"""Opening FMUs: FMI 2 and FMI 3 co-simulation components, archive checks, ``builtin:`` FMUs,
native-host checks and standards conformance.

:func:`open_fmu_component` is the one factory above both FMI versions.
"""

from __future__ import annotations

from pathlib import Path

from cosim.fmi.caches import read_description
from cosim.fmi.component import Component, VariableInfo
from cosim.fmi.fmi2 import Fmu2Component, FmuComponent
from cosim.fmi.fmi3 import Fmu3Component
from cosim.fmi.fmu_base import FmuBase

__all__ = ["Component", "VariableInfo", "FmuBase", "Fmu2Component", "FmuComponent", "Fmu3Component", "open_fmu_component"]


def open_fmu_component(name: str, path: str | Path) -> FmuBase:
    """A component for the FMU at ``path``, FMI 2.0 or 3.0 (model description read, nothing instantiated).

    Raises
    ------
    SystemDescriptionError
        When the file is not a readable FMI 2.0 or 3.0 co-simulation FMU.
    """
    description = read_description(Path(path))
    kind = Fmu3Component if description.fmiVersion == "3.0" else Fmu2Component
    return kind(name, Path(path), description)
