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

import _thread
import functools
import math
import re
import struct
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from typing import Any, NamedTuple

__all__ = ["Var", "Experiment", "MEASUREMENTS", "GROUPS", "nominal_model_parameters", "register_table", "FastAccess",
           "SharedValues", "SharedTable", "TableBinding", "unit_of", "log_error", "log_warning", "check_finite_inputs"]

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

    def index_variables(self, row: Callable[[], Sequence] | None = None, row_names: Sequence[str] = (),
                        feedthrough: bool = True) -> None:
        """Build the look-up tables (after every variable is registered).

        Parameters
        ----------
        row : callable, optional
            Returns the current outputs as one sequence, ordered as ``row_names``.
        row_names : sequence of str
            The output names in ``row`` order.
        feedthrough : bool
            Whether an output can change with the inputs between two calls of the FMU's own
            (the adapter's ``DIRECT_FEEDTHROUGH``); True when not known, which is always safe.
        """
        self._feedthrough = feedthrough
        self._row_names = tuple(row_names)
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

    def read(self, group: str, vrs) -> list:
        """The values of ``vrs``, all of ``group``."""
        return self._reader(group, vrs)()

    def write(self, group: str, vrs, values) -> None:
        """Set ``vrs``, all of ``group``, to ``values``."""
        table = self._set_tables[group]
        for vr, value in zip(vrs, values):
            table[vr](value)


_CONVERSIONS = {"Real": float, "Integer": int, "Boolean": bool}


# ---- values our loader serves from C (fmus/c/python_shared.c) ---------------------------------
_OFFER = "hopper_cosim_shared_values"  # in sys: the loaders' offers (a list each) by thread, while pythonfmu instantiates
_MAGIC, _LAYOUT, _HEADER = 0x56534348, 1, 32
_DIRTY, _VALID, _FEEDTHROUGH = 20, 21, 22
_KIND = {"Real": 1, "Integer": 2, "Boolean": 3}
_OUTPUT = 0x10
_PACKING = {"Real": "d", "Integer": "i", "Boolean": "?"}  # float64, int32, one byte 0 or 1
# What SharedValues' entries return to the loader (python_shared.c): done (stepped, or the outputs
# published), replay (the loader passes the call to pythonfmu, which replays what was met) and
# messages (the adapter logged: the loader has pythonfmu pass them on).
_DONE, _REPLAY, _MESSAGES = 1, 2, 4


class SharedTable:
    """An instance's inputs and outputs in one bytearray that our loader serves gets and sets from.

    The layout is python_shared.c's (its comment): a header, a kind and a slot per value
    reference, then the inputs and the outputs packed in the machine's byte order. The outputs
    are packed as the adapter's row, in one call; an adapter without a row that names every
    output shares its inputs only. Flags in the header: the loader sets *inputs changed* on a
    set it served; *outputs known* is set here when the row is packed for the present time and
    inputs, and cleared by the loader on any call that may change them.
    """

    def __init__(self, inputs: list[tuple[int, str, str]], outputs: dict[int, tuple[str, int]], row, row_length: int,
                 feedthrough: bool) -> None:
        """``inputs``: (value reference, name, group) each; ``outputs``: value reference to
        (group, position in the row); ``row`` gives the outputs, ``row_length`` long."""
        by_position = {position: (vr, group) for vr, (group, position) in outputs.items()}
        if sorted(by_position) != list(range(row_length)):
            outputs, by_position = {}, {}  # the row is not exactly the outputs: share the inputs only
        served = [vr for vr, _, _ in inputs] + list(outputs)
        capacity = max(served) + 1 if served else 0
        kinds_at = _HEADER
        slots_at = (kinds_at + capacity + 3) // 4 * 4
        inputs_at = slots_at + 4 * capacity
        input_format = "=" + "".join(_PACKING[group] for _, _, group in inputs)
        output_format = "=" + "".join(_PACKING[by_position[p][1]] for p in range(len(by_position)))
        outputs_at = inputs_at + struct.calcsize(input_format)
        self.bytes = bytearray(outputs_at + struct.calcsize(output_format))
        struct.pack_into("=5I", self.bytes, 0, _MAGIC, _LAYOUT, capacity, kinds_at, slots_at)
        self.bytes[_FEEDTHROUGH] = int(feedthrough)
        kinds, slots = bytearray(capacity), [0] * capacity
        for index, (vr, _, group) in enumerate(inputs):
            kinds[vr], slots[vr] = _KIND[group], inputs_at + struct.calcsize(input_format[:index + 1])
        for position, (vr, group) in by_position.items():
            kinds[vr] = _KIND[group] | _OUTPUT
            slots[vr] = outputs_at + struct.calcsize(output_format[:position + 1])
        self.bytes[kinds_at:kinds_at + capacity] = kinds
        struct.pack_into(f"={capacity}I", self.bytes, slots_at, *slots)
        self.feedthrough = feedthrough
        self.output_vrs = frozenset(outputs)
        self._names = tuple(name for _, name, _ in inputs)
        self._assign = _attribute_assignment(self._names)
        self._inputs, self._inputs_at = struct.Struct(input_format), inputs_at
        self._outputs, self._outputs_at = struct.Struct(output_format), outputs_at
        self._row = row if outputs else None
        self._pack_outputs = functools.partial(self._outputs.pack_into, self.bytes, outputs_at)

    def pull(self, slave) -> None:
        """The inputs the loader was given since the last pull, into ``slave``'s attributes."""
        if self.bytes[_DIRTY]:
            self.bytes[_DIRTY] = 0
            self._assign(slave, self._inputs.unpack_from(self.bytes, self._inputs_at))

    def push_inputs(self, slave) -> None:
        """``slave``'s input attributes into the table (they were changed in Python)."""
        self._inputs.pack_into(self.bytes, self._inputs_at, *(getattr(slave, name) for name in self._names))

    def publish(self, row: Sequence | None = None) -> None:
        """The present outputs (``row``, computed now if not given) into the table, for the loader
        to serve until something changes them."""
        if self._row is None:
            return
        try:
            self._pack_outputs(*(self._row() if row is None else row))
        except (struct.error, TypeError, ValueError, ArithmeticError):
            # Unserved then: the next get enters Python and reports whatever is wrong there.
            self.bytes[_VALID] = 0
            return
        self.bytes[_VALID] = 1


@functools.cache
def _attribute_assignment(names: tuple[str, ...]) -> Callable[[Any, tuple], None]:
    """``assign(slave, values)``: each of ``values`` to the attribute of ``slave`` named in
    ``names``, as one tuple assignment (a third of the time of a loop of setattr: this runs at
    every step of every FMU)."""
    if not names:
        return lambda slave, values: None
    if not all(name.isidentifier() for name in names):
        raise ValueError(f"input names must be identifiers: {names!r}")
    namespace: dict = {}
    targets = ", ".join(f"slave.{name}" for name in names)
    exec(f"def assign(slave, values):\n    {targets}, = values\n", namespace)  # noqa: S102 - names checked above
    return namespace["assign"]


class SharedValues:
    """Mixin, first among an FMU class's bases: its inputs and outputs in a :class:`SharedTable`.

    Under our loader (fmus/c/python_loader.c), a Python FMU's get or set of its inputs and
    published outputs is served in C, and Python runs only at the calls that compute: doStep,
    the initialization and state calls, and a get of outputs the loader does not know. The first
    two of those the loader makes by calling :meth:`_loader_step` and :meth:`_loader_refresh`
    directly, past pythonfmu's C++; whatever those meet that pythonfmu would report (an
    exception, an answer other than True or False) goes to pythonfmu, which replays it. So each
    call that enters Python first takes the inputs the loader was given (:meth:`SharedTable.pull`)
    and, when the FMU has no direct feedthrough, leaves its outputs published on the way out.
    An FMU with direct feedthrough publishes when a get computes its outputs, so they are
    computed at the same calls, from the same inputs, as without the table.

    Under any other binary (pythonfmu's own, or a class used in process) there is no offer and
    nothing changes.
    """

    _table: SharedTable | None = None
    _replay: tuple | None = None  # (exception, outcome) met by an entry, for pythonfmu's call to replay

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        offers = getattr(sys, _OFFER, None)  # by thread: the loader's in this one is for this FMU
        box = offers.get(_thread.get_ident()) if type(offers) is dict else None
        if type(box) is list and not box:  # the loader is instantiating this FMU
            self._table = self._shared_table()
            box.extend((self._table.bytes, self._loader_step, self._loader_refresh))
            self._table.push_inputs(self)
            if not self._table.feedthrough:
                self._table.publish()

    def _shared_table(self) -> SharedTable:
        inputs, outputs = [], {}
        positions = self._row_positions if self._row_source is not None else {}
        for vr, variable in sorted(self.vars.items()):
            group = self.variable_groups[vr]
            if group not in _KIND:
                continue
            causality = getattr(variable.causality, "name", str(variable.causality))
            if causality == "input":
                inputs.append((vr, variable.name, group))
            elif causality == "output" and vr in positions:
                outputs[vr] = (group, positions[vr])
        return SharedTable(inputs, outputs, self._row_source, len(self._row_names), self._feedthrough)

    def _entered(self) -> SharedTable | None:
        table = self._table
        if table is not None:
            table.pull(self)
        return table

    def _left(self, table: SharedTable | None, inputs_changed: bool = False) -> None:
        if table is not None:
            if inputs_changed:
                table.push_inputs(self)
            if not table.feedthrough:
                table.publish()

    # -- what the loader calls directly (python_shared.c), past pythonfmu's C++ ------------------
    def _messages(self) -> int:
        return _MESSAGES if self.log_queue else 0  # pythonfmu's (and pythonfmu3's) queue of messages to log

    def _loader_step(self, current_time: float, step_size: float) -> int:
        """doStep as the loader makes it: ``_DONE`` when the adapter stepped, 0 when it refused,
        ``_REPLAY`` when it raised or answered something else than True or False (the loader then
        calls pythonfmu's doStep, whose call of :meth:`do_step` meets the same again and reports
        it as it always did); ``_MESSAGES`` added when it logged."""
        table = self._table  # do_step below, written out: this runs at every step
        if table.bytes[_DIRTY]:
            table.pull(self)
        try:
            outcome = super().do_step(current_time, step_size)
        except BaseException as error:  # noqa: BLE001 - replayed through pythonfmu, which reports it
            self._replay = (error, None)
            return _REPLAY | self._messages()
        finally:
            if not table.feedthrough:
                table.publish()
        if outcome is True or outcome is False:
            return outcome | self._messages()
        self._replay = (None, outcome)
        return _REPLAY | self._messages()

    def _loader_refresh(self) -> int:
        """The outputs computed and published for a get the loader serves: ``_DONE``, or
        ``_REPLAY`` when computing them raised (pythonfmu's get then meets the same error);
        ``_MESSAGES`` added when the adapter logged."""
        table = self._table  # the loader asks only for outputs the table holds
        try:
            table.pull(self)
            row = self._row_source()
        except BaseException as error:  # noqa: BLE001 - replayed through pythonfmu, which reports it
            self._replay = (error, None)
            return _REPLAY | self._messages()
        table.publish(row)
        return _DONE | self._messages()

    def _replayed(self):
        error, outcome = self._replay
        self._replay = None
        if error is not None:
            raise error
        return outcome

    # -- pythonfmu's calls ----------------------------------------------------------------------
    def do_step(self, *arguments):
        table = self._table  # _called written out: this runs at every step in other hosts
        try:
            if self._replay is not None:
                return self._replayed()
            if table is not None and table.bytes[_DIRTY]:
                table.pull(self)
            return super().do_step(*arguments)
        except BaseException:
            _kept_from_pythonfmu(self)
            raise
        finally:
            if table is not None and not table.feedthrough:
                table.publish()

    def _called(self, method, *arguments, inputs_changed: bool = False, **options):
        """``method(*arguments, **options)`` between the table's pull and its publish; what it
        raises is kept from pythonfmu's extra release (:func:`_kept_from_pythonfmu`)."""
        table = self._entered()
        try:
            return method(*arguments, **options)
        except BaseException:
            _kept_from_pythonfmu(self)
            raise
        finally:
            self._left(table, inputs_changed)

    def setup_experiment(self, *arguments, **options):
        return self._called(super().setup_experiment, *arguments, **options)

    def enter_initialization_mode(self):
        return self._called(super().enter_initialization_mode)

    def exit_initialization_mode(self):
        return self._called(super().exit_initialization_mode)

    def terminate(self):
        return self._called(super().terminate)

    def _get_fmu_state(self):
        return self._called(super()._get_fmu_state)

    def _set_fmu_state(self, state) -> None:
        return self._called(super()._set_fmu_state, state, inputs_changed=True)

    def read(self, group: str, vrs) -> list:
        try:
            if self._replay is not None:
                return self._replayed()
            table = self._entered()
            values = super().read(group, vrs)
        except BaseException:
            _kept_from_pythonfmu(self)
            raise
        if table is not None and not table.output_vrs.isdisjoint(vrs):
            table.publish()  # computed now from the present inputs: served until they change
        return values

    def write(self, group: str, vrs, values) -> None:
        return self._called(super().write, group, vrs, values, inputs_changed=True)


# pythonfmu (0.7) and pythonfmu3 (0.3) release their references to the instance, its class and
# its log queue when a call raises (PySlaveInstance::handle_py_exception), and again when the
# instance is freed: one release too many, which frees them while they are still in use (a
# crash later, in the garbage collector, seen after a raising doStep). Each raise into pythonfmu
# keeps one more reference to the three here, for the process's life: an instance that raised
# is not freed at all, rather than freed twice.
_KEPT_FROM_PYTHONFMU: list = []


def _kept_from_pythonfmu(slave) -> None:
    _KEPT_FROM_PYTHONFMU.append((slave, type(slave), slave._get_log_queue()))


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
