"""The FMI 2.0 side of the adapters: pythonfmu's slave with the support module's tables.

An FMU's class derives from its adapter (which knows no FMI version) and from
:class:`Fmi2Slave` here, ``class HopperPlant(Adapter, Fmi2Slave)``; the build writes that
class into the FMU's script (:mod:`fmus.packaging.python_fmu`) and :func:`fmu_class` makes
the same class in a checkout. This module travels inside the FMI 2 FMUs.
"""

from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String
from pythonfmu import Fmi2Slave as _PythonFmuSlave
from pythonfmu.enums import Fmi2Status

try:  # inside the FMU the support module is top level; in a checkout it sits in the package
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

__all__ = ["Fmi2Slave", "SharedValues", "fmu_class"]

SharedValues = support.SharedValues  # first among an FMU class's bases (the build writes it so)


class Fmi2Slave(support.TableBinding, _PythonFmuSlave):
    """pythonfmu's FMI 2 slave for a :mod:`hopper_fmu_support` adapter (the adapter comes first
    in the FMU class's bases, so its hooks are the ones pythonfmu calls)."""

    KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
    CAUSALITY, VARIABILITY = Fmi2Causality, Fmi2Variability
    STATUS = {"error": Fmi2Status.error, "warning": Fmi2Status.warning}

    def register_independent(self, clock) -> None:
        """FMI 2 has no independent variable among the model's variables: nothing to register."""

    # pythonfmu's calls, onto the adapter's tables (support.FastAccess).
    def get_real(self, vrs):
        return self.read("Real", vrs)

    def get_integer(self, vrs):
        return self.read("Integer", vrs)

    def get_boolean(self, vrs):
        return self.read("Boolean", vrs)

    def set_real(self, vrs, values):
        self.write("Real", vrs, values)

    def set_integer(self, vrs, values):
        self.write("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self.write("Boolean", vrs, values)


def fmu_class(adapter: type, name: str | None = None) -> type:
    """The FMI 2 FMU class of ``adapter`` (named as the adapter unless ``name`` is given), as
    the build writes it into the FMU: for in-process use in a checkout."""
    return type(name or adapter.__name__, (SharedValues, adapter, Fmi2Slave), {"__module__": adapter.__module__})
