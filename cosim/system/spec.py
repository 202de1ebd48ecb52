"""System descriptions: components, connections and the experiment, from TOML.

A system file names each component (instance name, FMU, start values, step multiple), the
connections (``from = "plant.spring_deflection"``, ``to = "controller.spring_deflection"``,
optionally ``factor`` and ``offset`` for a unit change: target = factor * source + offset) and
the experiment (start, stop, step, coupling, optional order). FMU paths are relative to the
system file; ``builtin:NAME`` means this project's FMU of that name, built when missing or stale.

Everything is checked on load and every problem is reported at once, with the file and the
key that holds it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.system.overrides import Overrides

__all__ = ["ComponentSpec", "ConnectionSpec", "Experiment", "SystemSpec", "load_system", "SHIPPED_SYSTEMS"]

SHIPPED_SYSTEMS = {name: Path(__file__).with_name("shipped") / f"{name}.toml" for name in ("passive", "force")}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_REFERENCE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\.(\S+)$")  # instance.variable; the variable may be v[1,2] (an array element)


@dataclass(frozen=True)
class ComponentSpec:
    """One component: an FMU instance.

    Attributes
    ----------
    name : str
        Instance name, used as the column prefix (``plant.body_height``).
    fmu : str
        Path to the FMU (absolute, or relative to the system file) or ``builtin:NAME``.
    start : dict
        Start values of parameters and inputs, by variable name.
    step_multiple : int
        The component steps every ``step_multiple`` base steps.
    tolerance : float or None
        The relative tolerance passed to this FMU alone, over the experiment's.
    isolate : bool
        Host this FMU in a child process of its own (:mod:`cosim.fmi.isolation`), so that a crash
        in it is a step failure, not the end of the master.
    """

    name: str
    fmu: str
    start: dict = field(default_factory=dict)
    step_multiple: int = 1
    tolerance: float | None = None
    isolate: bool = False


@dataclass(frozen=True)
class ConnectionSpec:
    """An output feeding an input: ``target = factor * source + offset``."""

    source: str
    target: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def source_instance(self) -> str:
        return self.source.split(".", 1)[0]

    @property
    def source_variable(self) -> str:
        return self.source.split(".", 1)[1]

    @property
    def target_instance(self) -> str:
        return self.target.split(".", 1)[0]

    @property
    def target_variable(self) -> str:
        return self.target.split(".", 1)[1]


@dataclass(frozen=True)
class Experiment:
    """Time grid and coupling.

    Attributes
    ----------
    start : float
        Start time [s].
    stop : float or None
        Stop time [s]; None leaves it to the caller (the CLI uses three nominal periods).
    step : float
        Base communication step [s], > 0.
    coupling : str
        ``gauss-seidel`` or ``jacobi``.
    order : tuple of str or None
        Explicit Gauss-Seidel order; None derives it from the FMUs' direct feedthrough.
    tolerance : float or None
        Relative tolerance passed to every FMU at its setup (FMUs with an internal
        variable-step solver use it); None passes each FMU's own default tolerance, if its
        model description gives one.
    """

    start: float = 0.0
    stop: float | None = None
    step: float = 1e-3
    coupling: str = "gauss-seidel"
    order: tuple[str, ...] | None = None
    tolerance: float | None = None


@dataclass(frozen=True)
class SystemSpec:
    """A whole system. ``base_dir`` resolves relative FMU paths; ``source`` names the file."""

    components: tuple[ComponentSpec, ...]
    connections: tuple[ConnectionSpec, ...]
    experiment: Experiment = Experiment()
    base_dir: Path = Path(".")
    source: str = "<system>"
    # Keeps a folder alive as long as the system (an extracted SSP's FMUs live there).
    workspace: object = field(default=None, compare=False, repr=False)
    # What the user typed to set a value that the file did not ("start:plant.body_mass" ->
    # "--set plant.body_mass=12", "fmu:controller" -> "--fmu controller=C.fmu"), so a problem
    # with it names the option rather than a file the user never opened.
    origins: dict = field(default_factory=dict, compare=False, repr=False)

    def origin(self, key: str, default: str) -> str:
        """Where the value ``key`` (``start:inst.var`` or ``fmu:inst``) came from, else ``default``."""
        return self.origins.get(key, default)

    def component(self, name: str) -> ComponentSpec:
        """The component called ``name`` (KeyError if there is none)."""
        for component in self.components:
            if component.name == name:
                return component
        raise KeyError(name)

    def with_overrides(self, overrides: Overrides) -> SystemSpec:
        """A copy with ``overrides`` applied: FMUs swapped, start values added or replaced,
        experiment fields changed, and what the user typed for each kept for messages.

        This is the one place a system is changed from outside its file; :meth:`with_fmu`,
        :meth:`with_start_values` and :meth:`with_experiment` are short forms of it.

        Raises
        ------
        SystemDescriptionError
            Listing every override of an unknown instance and every invalid experiment field.
        """
        problems = []
        names = [c.name for c in self.components]
        for instance, (_, origin) in overrides.fmus.items():
            if instance not in names:
                problems.append(f"{origin or f'fmu of {instance!r}'}: no component {instance!r}; components: {', '.join(names)}")
        for instance, origin in overrides.isolate.items():
            if instance not in names:
                problems.append(f"{origin or 'isolate'}: no component {instance!r}{did_you_mean(instance, names)}; "
                                f"components: {', '.join(names)}")
        for key in overrides.starts:
            instance, _, variable = key.partition(".")
            if instance not in names or not variable:
                problems.append(f"start value {key!r}: unknown instance {instance!r}{did_you_mean(instance, names)}; "
                                f"instances: {', '.join(names)}")
        experiment = overrides.experiment_of(self.experiment)
        _check_experiment(experiment, f"{self.source}: [experiment]", problems)
        if problems:
            raise SystemDescriptionError(problems)
        components = tuple(replace(c, fmu=overrides.fmu_of(c), start=overrides.start_of(c), isolate=c.isolate or c.name in overrides.isolate)
                           for c in self.components)
        return replace(self, components=components, experiment=experiment, origins={**self.origins, **overrides.origins()})

    def with_fmu(self, instance: str, fmu: str, origin: str | None = None) -> SystemSpec:
        """A copy with the FMU of ``instance`` replaced (KeyError for an unknown instance);
        ``origin`` is what the user typed, for messages."""
        self.component(instance)
        return self.with_overrides(Overrides(fmus={instance: (fmu, origin or "")}))

    def with_start_values(self, values: dict[str, object], origins: dict[str, str] | None = None) -> SystemSpec:
        """A copy with start values ``{"inst.var": value}`` added or overridden; ``origins``
        (``{"inst.var": "--set inst.var=TEXT"}``) say what the user typed, for messages."""
        origins = origins or {}
        return self.with_overrides(Overrides(starts={key: (value, origins.get(key, "")) for key, value in values.items()}))

    def with_experiment(self, **changes) -> SystemSpec:
        """A copy with experiment fields changed (None values are ignored)."""
        return self.with_overrides(Overrides(experiment=changes))

    def resolve_fmu(self, component: ComponentSpec) -> str:
        """The FMU path of ``component`` (``builtin:`` kept as is for the caller to build)."""
        if component.fmu.startswith("builtin:"):
            return component.fmu
        if component.fmu.startswith("data:"):  # recorded signals: the file, relative to the system's folder
            path = Path(component.fmu[len("data:"):]).expanduser()
            return "data:" + str(path if path.is_absolute() else (self.base_dir / path))
        path = Path(component.fmu).expanduser()
        return str(path if path.is_absolute() else (self.base_dir / path))


def flat_items(value) -> list:
    """A start value's scalars: itself, or every item of a (nested) list for an array, in
    row-major order."""
    if isinstance(value, (list, tuple)):
        return [v for item in value for v in flat_items(item)]
    return [value]


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_experiment(experiment: Experiment, where: str, problems: list[str]) -> None:
    if not _number(experiment.start):
        problems.append(f"{where} start = {experiment.start!r}: must be a finite number")
    if experiment.stop is not None and not _number(experiment.stop):
        problems.append(f"{where} stop = {experiment.stop!r}: must be a finite number")
    elif experiment.stop is not None and _number(experiment.start) and not experiment.stop > experiment.start:
        problems.append(f"{where} stop = {experiment.stop!r}: must be after start = {experiment.start!r}")
    if not _number(experiment.step) or not experiment.step > 0:
        problems.append(f"{where} step = {experiment.step!r}: must be a finite number > 0")
    if experiment.tolerance is not None and (not _number(experiment.tolerance) or not experiment.tolerance > 0):
        problems.append(f"{where} tolerance = {experiment.tolerance!r}: must be a finite number > 0")
    # The name is the engine's to look up (cosim.engine.coupling.coupling_named: the one registry),
    # which every run and the command line's choices do; here only its type.
    if not isinstance(experiment.coupling, str) or not experiment.coupling:
        problems.append(f"{where} coupling = {experiment.coupling!r}: must be the name of a coupling")
    if experiment.order is not None and (
        not isinstance(experiment.order, (list, tuple)) or not all(isinstance(n, str) for n in experiment.order)
    ):
        problems.append(f"{where} order = {experiment.order!r}: must be a list of instance names")


def _unknown_keys(table: dict, allowed: set[str], where: str, problems: list[str]) -> None:
    for key in table:
        if key not in allowed:
            problems.append(f"{where}: unknown key {key!r}; allowed: {', '.join(sorted(allowed))}")


def parse_system(data: dict, base_dir: Path, source: str) -> SystemSpec:
    """Build and check a :class:`SystemSpec` from parsed TOML data.

    Raises
    ------
    SystemDescriptionError
        Listing every problem of the components, the connections and the experiment.
    """
    problems: list[str] = []
    _unknown_keys(data, {"components", "connections", "experiment"}, source, problems)
    raw_components = data.get("components", [])
    if not isinstance(raw_components, list) or not raw_components:
        problems.append(f"{source}: needs at least one [[components]] table")
        raw_components = []
    names: set[str] = set()
    components = [component for i, raw in enumerate(raw_components)
                  if (component := _component(raw, f"{source}: components[{i}]", source, names, problems)) is not None]
    raw_connections = data.get("connections", [])
    if not isinstance(raw_connections, list):
        problems.append(f"{source}: connections must be an array of tables")
        raw_connections = []
    connections = [connection for i, raw in enumerate(raw_connections)
                   if (connection := _connection(raw, f"{source}: connections[{i}]", problems)) is not None]
    experiment = _experiment(data.get("experiment", {}), source, problems)
    if problems:
        raise SystemDescriptionError(problems)
    return SystemSpec(tuple(components), tuple(connections), experiment, base_dir, source)


def _component(raw, where: str, source: str, names: set[str], problems: list[str]) -> ComponentSpec | None:
    """One ``[[components]]`` table (``names``: the names so far, this one added), or None
    when it has no usable name."""
    if not isinstance(raw, dict):
        problems.append(f"{where}: must be a table")
        return None
    _unknown_keys(raw, {"name", "fmu", "start", "step_multiple", "tolerance", "isolate"}, where, problems)
    name, fmu = raw.get("name"), raw.get("fmu")
    if not isinstance(name, str) or not _NAME.match(name):
        problems.append(f"{where}: name = {name!r} must be an identifier (letters, digits, _)")
        return None
    where = f"{source}: component {name!r}"
    if name in names:
        problems.append(f"{where}: the name is used twice")
    names.add(name)
    if not isinstance(fmu, str) or not fmu:
        problems.append(f"{where}: fmu = {fmu!r} must be a path or builtin:NAME")
    start = raw.get("start", {})
    if not isinstance(start, dict):
        problems.append(f"{where}: start must be a table of variable = value")
        start = {}
    for variable, value in start.items():
        items = flat_items(value)
        if any(isinstance(v, float) and not math.isfinite(v) for v in items):
            problems.append(f"{where}: start value {variable} = {value!r} is not finite")
        elif not items or not all(isinstance(v, (int, float, bool, str)) for v in items):
            problems.append(f"{where}: start value {variable} = {value!r} must be a number, boolean or string, "
                            f"or a list of them for an array")
    multiple = raw.get("step_multiple", 1)
    if isinstance(multiple, bool) or not isinstance(multiple, int) or multiple < 1:
        problems.append(f"{where}: step_multiple = {multiple!r} must be an integer >= 1")
    tolerance = raw.get("tolerance")
    if tolerance is not None and (not _number(tolerance) or not tolerance > 0):
        problems.append(f"{where}: tolerance = {tolerance!r} must be a finite number > 0")
        tolerance = None
    isolate = raw.get("isolate", False)
    if not isinstance(isolate, bool):
        problems.append(f"{where}: isolate = {isolate!r} must be true or false")
        isolate = False
    return ComponentSpec(name, fmu if isinstance(fmu, str) else "", dict(start), multiple,
                         float(tolerance) if tolerance is not None else None, isolate)


def _connection(raw, where: str, problems: list[str]) -> ConnectionSpec | None:
    """One ``[[connections]]`` table, or None when an end is not a name."""
    if not isinstance(raw, dict):
        problems.append(f"{where}: must be a table with from and to")
        return None
    _unknown_keys(raw, {"from", "to", "factor", "offset"}, where, problems)
    ends = []
    for key in ("from", "to"):
        value = raw.get(key)
        if not isinstance(value, str) or not _REFERENCE.match(value):
            problems.append(f"{where}: {key} = {value!r} must be instance.variable")
        ends.append(value)
    factor, offset = raw.get("factor", 1.0), raw.get("offset", 0.0)
    for key, value in (("factor", factor), ("offset", offset)):
        if not _number(value):
            problems.append(f"{where}: {key} = {value!r} must be a finite number")
    if not all(isinstance(e, str) for e in ends):
        return None
    return ConnectionSpec(ends[0], ends[1], float(factor) if _number(factor) else 1.0, float(offset) if _number(offset) else 0.0)


def _experiment(raw_experiment, source: str, problems: list[str]) -> Experiment:
    """The ``[experiment]`` table, checked."""
    if not isinstance(raw_experiment, dict):
        problems.append(f"{source}: [experiment] must be a table")
        raw_experiment = {}
    _unknown_keys(raw_experiment, {"start", "stop", "step", "coupling", "order", "tolerance"}, f"{source}: [experiment]", problems)
    order = raw_experiment.get("order")
    experiment = Experiment(
        start=raw_experiment.get("start", 0.0),
        stop=raw_experiment.get("stop"),
        step=raw_experiment.get("step", 1e-3),
        coupling=raw_experiment.get("coupling", "gauss-seidel"),
        order=tuple(order) if isinstance(order, list) else order,
        tolerance=raw_experiment.get("tolerance"),
    )
    _check_experiment(experiment, f"{source}: [experiment]", problems)
    return experiment


def load_system(path: str | Path) -> SystemSpec:
    """Read and check a TOML system file (see the module docstring for the format).

    Raises
    ------
    SystemDescriptionError
        For an unreadable file, a TOML syntax error (with its line and column) or any invalid
        entry (all of them).
    """
    import tomllib  # here: a run of an SSP does not need it (3 ms at every start otherwise)

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise SystemDescriptionError(f"{path}: cannot read the system file: {error.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SystemDescriptionError(f"{path}: not valid TOML: {error}") from None
    return parse_system(data, path.resolve().parent, str(path))
