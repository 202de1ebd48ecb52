"""The FMI 3.0 side of the adapters: pythonfmu3's slave with the support module's tables.

As :mod:`hopper_fmi2` for FMI 3: an FMU's class is ``class HopperPlant3(Adapter, Fmi3Slave)``.
The adapters' Real, Integer, Boolean and String become Float64, Int32, Boolean and String, with
the same names, causalities, variabilities, descriptions and start values. This module travels
inside the FMI 3 FMUs (whose Python modules have names of their own, so that an FMI 2 and an
FMI 3 FMU of this project load into one process side by side).
"""

from __future__ import annotations

from pythonfmu3 import Boolean, Float64, Fmi3Causality, Fmi3Status, Fmi3Variability, Int32, String
from pythonfmu3 import Fmi3Slave as _PythonFmuSlave

try:  # inside the FMU the support module is top level; in a checkout it sits in the package
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

__all__ = ["Fmi3Slave", "SharedValues", "fmu_class"]

SharedValues = support.SharedValues  # first among an FMU class's bases (the build writes it so)


class Fmi3Slave(support.TableBinding, _PythonFmuSlave):
    """pythonfmu3's FMI 3 co-simulation slave for a :mod:`hopper_fmu_support` adapter."""

    KINDS = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
    CAUSALITY, VARIABILITY = Fmi3Causality, Fmi3Variability
    STATUS = {"error": Fmi3Status.error, "warning": Fmi3Status.warning}

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        # pythonfmu3 reads these from the instance (pythonfmu from the class, where the adapter has them).
        cls = type(self)
        self.author, self.description = getattr(cls, "author", None), getattr(cls, "description", None)
        self.default_experiment = getattr(cls, "default_experiment", None)

    def variable_options(self, var: support.Var) -> dict:
        """A Float64 carries its unit in pythonfmu3's description (the build completes the rest)."""
        return {"unit": support.unit_of(var.description)} if var.type == "Real" else {}

    def register_independent(self, clock) -> None:
        """Register ``time``, the independent variable FMI 3 wants exactly one of, read from ``clock``."""
        variable = Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous,
                           description="Simulation time [s]", unit="s", getter=clock)
        self.register_variable(variable)
        self.variable_groups[variable.value_reference] = "Real"

    # pythonfmu3's calls, onto the adapter's tables (support.FastAccess).
    def get_float64(self, vrs):
        return self.read("Real", vrs)

    def get_int32(self, vrs):
        return self.read("Integer", vrs)

    def get_boolean(self, vrs):
        return self.read("Boolean", vrs)

    def set_float64(self, vrs, values):
        self.write("Real", vrs, values)

    def set_int32(self, vrs, values):
        self.write("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self.write("Boolean", vrs, values)


def fmu_class(adapter: type, name: str) -> type:
    """The FMI 3 FMU class ``name`` of ``adapter``, as the build writes it into the FMU: for
    in-process use in a checkout."""
    return type(name, (SharedValues, adapter, Fmi3Slave), {"__module__": adapter.__module__})
