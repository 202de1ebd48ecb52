"""Shared glue of the three pythonfmu adapters: variable tables, logging, FMU state.

This module travels inside every FMU (its name is unique so that FMUs loaded into one process
do not shadow each other's modules). It holds no physics.

A variable table is a list of :class:`Var`: name, type, causality, start value and a
description that ends with the unit in FMI syntax ("Toe force [N]"); the build reads the unit
from there into real unit definitions, so the unit is written once.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["Var", "register_table", "FastAccess", "unit_of", "log_error", "log_warning", "check_finite_inputs", "Fmi2Status"]

_UNIT = re.compile(r"\[([^\]]+)\]\s*$")
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


@dataclass(frozen=True)
class Var:
    """One FMU variable.

    Attributes
    ----------
    name : str
        Flat snake_case name.
    type : str
        ``Real``, ``Integer``, ``Boolean`` or ``String``.
    causality : str
        ``parameter``, ``input`` or ``output``.
    description : str
        Meaning, ending with the unit in brackets for Reals ("Body height [m]").
    start : Any
        Start value of parameters and inputs (outputs take none).
    """

    name: str
    type: str
    causality: str
    description: str
    start: Any = None


def unit_of(description: str) -> str | None:
    """The unit at the end of a description (``"Toe force [N]"`` gives ``"N"``), else None."""
    match = _UNIT.search(description)
    return match.group(1) if match else None


def _variability(var: Var) -> Fmi2Variability:
    if var.causality == "parameter":
        return Fmi2Variability.fixed
    return Fmi2Variability.continuous if var.type == "Real" else Fmi2Variability.discrete


def register_table(slave: Fmi2Slave, table: list[Var], getters: dict[str, Callable[[], Any]]) -> None:
    """Register every variable of ``table`` on ``slave``.

    Parameters and inputs are plain attributes of the slave (set to their start values here);
    outputs are read through ``getters[name]``, so they always reflect the current state.
    """
    for var in table:
        kind = _TYPES[var.type]
        causality = getattr(Fmi2Causality, var.causality)
        if var.causality == "output":
            variable = kind(var.name, causality=causality, variability=_variability(var),
                            description=var.description, getter=getters[var.name])
        else:
            setattr(slave, var.name, var.start)
            variable = kind(var.name, causality=causality, variability=_variability(var), description=var.description)
        slave.register_variable(variable)


class FastAccess:
    """Mixin replacing pythonfmu's per-variable get/set loops by table look-ups.

    pythonfmu checks each variable's type with isinstance and calls it through two lambdas on
    every access; here the getters and setters are gathered once per type, by value reference,
    after registration (:meth:`index_variables`). A value reference of the wrong type raises
    KeyError, which pythonfmu reports as an error, as before.
    """

    def index_variables(self) -> None:
        tables = {Real: {}, Integer: {}, Boolean: {}, String: {}}
        setters = {Real: {}, Integer: {}, Boolean: {}, String: {}}
        for vr, variable in self.vars.items():
            kind = type(variable)
            tables[kind][vr] = variable.getter
            if variable.setter is not None:
                setters[kind][vr] = variable.setter
        self._get_tables, self._set_tables = tables, setters

    def get_real(self, vrs):
        table = self._get_tables[Real]
        return [float(table[vr]()) for vr in vrs]

    def get_integer(self, vrs):
        table = self._get_tables[Integer]
        return [int(table[vr]()) for vr in vrs]

    def get_boolean(self, vrs):
        table = self._get_tables[Boolean]
        return [bool(table[vr]()) for vr in vrs]

    def set_real(self, vrs, values):
        table = self._set_tables[Real]
        for vr, value in zip(vrs, values):
            table[vr](value)

    def set_integer(self, vrs, values):
        table = self._set_tables[Integer]
        for vr, value in zip(vrs, values):
            table[vr](value)

    def set_boolean(self, vrs, values):
        table = self._set_tables[Boolean]
        for vr, value in zip(vrs, values):
            table[vr](value)


def log_error(slave: Fmi2Slave, time: float, message: str) -> None:
    """Log ``message`` at Error status, prefixed with the instance name and the time."""
    slave.log(f"{slave.instance_name} at t = {time!r} s: {message}", Fmi2Status.error)


def log_warning(slave: Fmi2Slave, time: float, message: str) -> None:
    """Log ``message`` at Warning status, prefixed with the instance name and the time."""
    slave.log(f"{slave.instance_name} at t = {time!r} s: {message}", Fmi2Status.warning)


def check_finite_inputs(slave: Fmi2Slave, names: tuple[str, ...]) -> list[str]:
    """Names and values of the Real inputs of ``slave`` that are not finite numbers."""
    try:  # the usual case, all finite floats, in one pass
        if math.isfinite(math.fsum(getattr(slave, name) for name in names)):
            return []
    except (TypeError, ValueError, OverflowError):
        pass
    bad = []
    for name in names:
        value = getattr(slave, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            bad.append(f"{name} = {value!r}")
    return bad
