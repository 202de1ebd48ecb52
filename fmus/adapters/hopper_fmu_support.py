"""Shared glue of the pythonfmu adapters: variable tables, fast value access, logging, checks.

This module travels inside every FMU (its name is unique so that FMUs loaded into one process
do not shadow each other's modules). It holds no physics, and no FMI version: it imports
neither pythonfmu nor pythonfmu3, so the same adapter serves an FMI 2.0 FMU and an FMI 3.0 one.
The FMI side is the binding the FMU's class also derives from (``hopper_fmi2.Fmi2Slave`` or
``hopper_fmi3.Fmi3Slave``): it registers a table's variables with its version's types
(:meth:`register_table` here calls it), maps its version's get and set calls onto
:class:`FastAccess` and logs at its version's statuses.

A variable table is a list of :class:`Var`: name, type, causality, start value and a
description that ends with the unit in FMI syntax ("Toe force [N]"); the build reads the unit
from there into real unit definitions, so the unit is written once.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from typing import Any, NamedTuple

__all__ = ["Var", "Experiment", "MEASUREMENTS", "GROUPS", "nominal_model_parameters", "register_table", "FastAccess",
           "TableBinding", "unit_of", "log_error", "log_warning", "check_finite_inputs"]

_UNIT = re.compile(r"\[([^\]]+)\]\s*$")
# The four kinds of value an adapter exchanges (FMI 2 names; FMI 3 calls them Float64, Int32,
# Boolean, String).
GROUPS = ("Real", "Integer", "Boolean", "String")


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


class Experiment(NamedTuple):
    """An FMU's default experiment, read by either pythonfmu's model description writer (the
    field names are theirs)."""

    start_time: float
    stop_time: float
    step_size: float
    tolerance: float | None = None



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


def register_table(slave, table: list[Var], getters: dict[str, Callable[[], Any]], clock: Callable[[], float]) -> None:
    """Register every variable of ``table`` on ``slave``, with the types of its FMI version.

    Parameters and inputs are plain attributes of the slave (set to their start values here);
    outputs are read through ``getters[name]``, so they always reflect the current state.
    ``clock`` gives the FMU's time [s], for FMI 3's independent variable (registered after the
    table, so that the table's value references are the same in both versions).
    """
    slave.variable_groups = {}
    for var in table:
        if var.causality != "output":
            setattr(slave, var.name, var.start)
        slave.register_table_variable(var, getters.get(var.name) if var.causality == "output" else None)
    slave.register_independent(clock)


class TableBinding:
    """What the two FMI bindings share: a table variable registered with its version's types.

    A binding (``hopper_fmi2.Fmi2Slave``, ``hopper_fmi3.Fmi3Slave``) derives from this and its
    pythonfmu's slave and names its version's variable classes by group (``KINDS``), its
    causality and variability enumerations and its log statuses.
    """

    KINDS: dict = {}
    CAUSALITY: Any = None
    VARIABILITY: Any = None
    STATUS: dict = {}

    def variable_options(self, var: Var) -> dict:
        """Keyword arguments of the variable class beyond the common ones (none by default)."""
        return {}

    def register_table_variable(self, var: Var, getter: Callable[[], Any] | None = None) -> None:
        """Register one table variable: parameters fixed, Reals continuous, the others discrete."""
        variability = (self.VARIABILITY.fixed if var.causality == "parameter"
                       else self.VARIABILITY.continuous if var.type == "Real" else self.VARIABILITY.discrete)
        options = {"getter": getter} if getter is not None else {}
        variable = self.KINDS[var.type](var.name, causality=getattr(self.CAUSALITY, var.causality), variability=variability,
                                        description=var.description, **options, **self.variable_options(var))
        self.register_variable(variable)
        self.variable_groups[variable.value_reference] = var.type

    def log_at(self, level: str, message: str) -> None:
        """Log ``message`` at ``level`` ("error" or "warning")."""
        self.log(message, self.STATUS[level])


class FastAccess:
    """Mixin replacing pythonfmu's per-variable get/set loops by table look-ups.

    pythonfmu (both versions) checks each variable's type with isinstance and calls it through
    two lambdas on every access. Here the getters and setters are gathered once per group
    (:data:`GROUPS`), by value reference, after registration (:meth:`index_variables`), and a
    read of the same value references as before (a master reads the same outputs every step)
    reuses a reader made for them. When the adapter gives a *row* (a function returning all
    outputs at once, in a known order), that reader picks the values out of one row in C
    (``operator.itemgetter``) instead of calling one getter per value. The binding's calls under
    its version's names (``get_real``, ``get_float64``, ``set_int32``...) are a group's reader
    and :meth:`write`.

    A value reference of the wrong type raises KeyError, which pythonfmu reports as an error.
    """

    _READER_LIMIT = 64  # distinct value-reference lists remembered per group

    def index_variables(self, row: Callable[[], Sequence] | None = None, row_names: Sequence[str] = ()) -> None:
        """Build the look-up tables (after every variable is registered).

        Parameters
        ----------
        row : callable, optional
            Returns the current outputs as one sequence, ordered as ``row_names``.
        row_names : sequence of str
            The output names in ``row`` order.
        """
        tables = {group: {} for group in GROUPS}
        setters = {group: {} for group in GROUPS}
        for vr, variable in self.vars.items():
            group = self.variable_groups[vr]
            tables[group][vr] = variable.getter
            if variable.setter is not None:
                setters[group][vr] = variable.setter
        self._get_tables, self._set_tables = tables, setters
        position = {name: index for index, name in enumerate(row_names)}
        self._row_source = row
        self._row_positions = {vr: position[v.name] for vr, v in self.vars.items() if v.name in position}
        self._readers = {"Real": {}, "Integer": {}, "Boolean": {}}

    def _reader(self, group: str, vrs) -> Callable[[], list]:
        key = tuple(vrs)
        readers = self._readers[group]
        reader = readers.get(key)
        if reader is not None:
            return reader
        convert = _CONVERSIONS[group]
        table = self._get_tables[group]
        getters = [table[vr] for vr in key]  # KeyError for a value reference of another type
        row, positions = self._row_source, self._row_positions
        real = group == "Real"
        if row is not None and key and all(vr in positions for vr in key):
            pick = itemgetter(*(positions[vr] for vr in key))
            if len(key) == 1:
                reader = (lambda: [pick(row())]) if real else (lambda: [convert(pick(row()))])
            else:
                # Real outputs are floats already (pythonfmu converts with PyFloat_AsDouble).
                reader = (lambda: list(pick(row()))) if real else (lambda: [convert(v) for v in pick(row())])
        else:
            reader = lambda: [convert(getter()) for getter in getters]  # noqa: E731
        if len(readers) >= self._READER_LIMIT:
            readers.clear()
        readers[key] = reader
        return reader

    def write(self, group: str, vrs, values) -> None:
        """Set ``vrs``, all of ``group``, to ``values``."""
        table = self._set_tables[group]
        for vr, value in zip(vrs, values):
            table[vr](value)


_CONVERSIONS = {"Real": float, "Integer": int, "Boolean": bool}


def log_error(slave, time: float, message: str) -> None:
    """Log ``message`` at Error status, prefixed with the instance name and the time."""
    slave.log_at("error", f"{slave.instance_name} at t = {time!r} s: {message}")


def log_warning(slave, time: float, message: str) -> None:
    """Log ``message`` at Warning status, prefixed with the instance name and the time."""
    slave.log_at("warning", f"{slave.instance_name} at t = {time!r} s: {message}")


def check_finite_inputs(slave, names: tuple[str, ...]) -> list[str]:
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


@functools.cache
def _attributes(names: tuple[str, ...]) -> attrgetter:
    return attrgetter(*names)
