"""Shared glue of the three pythonfmu adapters: variable tables, logging, FMU state.

This module travels inside every FMU (its name is unique so that FMUs loaded into one process
do not shadow each other's modules). It holds no physics.

A variable table is a list of :class:`Var`: name, type, causality, start value and a
description that ends with the unit in FMI syntax ("Toe force [N]"); the build reads the unit
from there into real unit definitions, so the unit is written once.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from typing import Any, Callable, Sequence

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["Var", "MEASUREMENTS", "nominal_model_parameters", "register_table", "FastAccess", "unit_of", "log_error", "log_warning", "check_finite_inputs", "Fmi2Status"]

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


# A controller's nominal model (controller.model.NominalModelParameters): name and description.
_NOMINAL_MODEL = (
    ("body_mass", "Nominal body mass m [kg]"),
    ("gravity", "Nominal gravitational acceleration g [m/s2]"),
    ("spring_stiffness", "Leg spring stiffness k, also the force sensor's gain [N/m]"),
    ("spring_rest_length", "Unstretched leg spring length l_s [m]"),
    ("actuator_rest_length", "Actuator length l_a at motor angle 0 [m]"),
    ("initial_body_height", "Nominal apex y0 [m]"),
    ("initial_motor_angle", "Retract target theta0 [rad]"),
    ("output_radius", "Transmission output radius r [m]"),
    ("gear_ratio", "Transmission ratio G [1]"),
    ("reflected_inertia", "Reflected inertia I [kg.m2]"),
    ("motor_torque_limit", "Saturation of the command [N.m]"),
)


# What a force controller measures: its inputs, the same for every controller FMU here.
MEASUREMENTS = (
    Var("spring_deflection", "Real", "input", "Measured spring compression x; F_m = k x [m]", 0.0),
    Var("spring_deflection_rate", "Real", "input", "Measured compression rate x' [m/s]", 0.0),
    Var("motor_angle", "Real", "input", "Measured motor angle theta [rad]", 0.0),
    Var("motor_velocity", "Real", "input", "Measured motor velocity theta' [rad/s]", 0.0),
)


def nominal_model_parameters(defaults, **descriptions: str) -> list[Var]:
    """The parameter variables of a controller's nominal model, started at ``defaults``' values;
    ``descriptions`` replaces the description of some (each still ends with its unit)."""
    return [Var(name, "Real", "parameter", descriptions.get(name, text), getattr(defaults, name)) for name, text in _NOMINAL_MODEL]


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
    every access. Here the getters and setters are gathered once per type, by value reference,
    after registration (:meth:`index_variables`), and a read of the same value references as
    before (a master reads the same outputs every step) reuses a reader made for them. When
    the adapter gives a *row* (a function returning all outputs at once, in a known order),
    that reader picks the values out of one row in C (``operator.itemgetter``) instead of
    calling one getter per value.

    A value reference of the wrong type raises KeyError, which pythonfmu reports as an error.
    """

    _READER_LIMIT = 64  # distinct value-reference lists remembered per type

    def index_variables(self, row: Callable[[], Sequence] | None = None, row_names: Sequence[str] = ()) -> None:
        """Build the look-up tables (after every variable is registered).

        Parameters
        ----------
        row : callable, optional
            Returns the current outputs as one sequence, ordered as ``row_names``.
        row_names : sequence of str
            The output names in ``row`` order.
        """
        tables = {Real: {}, Integer: {}, Boolean: {}, String: {}}
        setters = {Real: {}, Integer: {}, Boolean: {}, String: {}}
        for vr, variable in self.vars.items():
            kind = type(variable)
            tables[kind][vr] = variable.getter
            if variable.setter is not None:
                setters[kind][vr] = variable.setter
        self._get_tables, self._set_tables = tables, setters
        position = {name: index for index, name in enumerate(row_names)}
        self._row_source = row
        self._row_positions = {vr: position[v.name] for vr, v in self.vars.items() if v.name in position}
        self._readers = {Real: {}, Integer: {}, Boolean: {}}

    def _reader(self, kind, vrs) -> Callable[[], list]:
        key = tuple(vrs)
        readers = self._readers[kind]
        reader = readers.get(key)
        if reader is not None:
            return reader
        convert = {Real: float, Integer: int, Boolean: bool}[kind]
        table = self._get_tables[kind]
        getters = [table[vr] for vr in key]  # KeyError for a value reference of another type
        row, positions = self._row_source, self._row_positions
        if row is not None and key and all(vr in positions for vr in key):
            pick = itemgetter(*(positions[vr] for vr in key))
            if len(key) == 1:
                reader = (lambda: [pick(row())]) if kind is Real else (lambda: [convert(pick(row()))])
            else:
                # Real outputs are floats already (pythonfmu converts with PyFloat_AsDouble).
                reader = (lambda: list(pick(row()))) if kind is Real else (lambda: [convert(v) for v in pick(row())])
        else:
            reader = lambda: [convert(getter()) for getter in getters]  # noqa: E731
        if len(readers) >= self._READER_LIMIT:
            readers.clear()
        readers[key] = reader
        return reader

    def get_real(self, vrs):
        return self._reader(Real, vrs)()

    def get_integer(self, vrs):
        return self._reader(Integer, vrs)()

    def get_boolean(self, vrs):
        return self._reader(Boolean, vrs)()

    def _set(self, kind, vrs, values) -> None:
        table = self._set_tables[kind]
        for vr, value in zip(vrs, values):
            table[vr](value)

    def set_real(self, vrs, values):
        self._set(Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set(Integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._set(Boolean, vrs, values)


def log_error(slave: Fmi2Slave, time: float, message: str) -> None:
    """Log ``message`` at Error status, prefixed with the instance name and the time."""
    slave.log(f"{slave.instance_name} at t = {time!r} s: {message}", Fmi2Status.error)


def log_warning(slave: Fmi2Slave, time: float, message: str) -> None:
    """Log ``message`` at Warning status, prefixed with the instance name and the time."""
    slave.log(f"{slave.instance_name} at t = {time!r} s: {message}", Fmi2Status.warning)


def check_finite_inputs(slave: Fmi2Slave, names: tuple[str, ...]) -> list[str]:
    """Names and values of the Real inputs of ``slave`` that are not finite numbers."""
    try:  # the usual case, all finite floats, in one pass
        values = _attributes(names)(slave)
        if math.isfinite(sum(values) if len(names) > 1 else values):
            return []
    except (TypeError, ValueError, OverflowError):
        pass
    bad = []
    for name in names:
        value = getattr(slave, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            bad.append(f"{name} = {value!r}")
    return bad


@functools.lru_cache(maxsize=None)
def _attributes(names: tuple[str, ...]) -> attrgetter:
    return attrgetter(*names)
