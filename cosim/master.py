"""The co-simulation master: wires components by their model descriptions and steps them.

Time is an integer clock: sample n is at ``start + n * step``; the last sample is the stop time
itself (when the step does not divide the interval, the last step is shortened to land on it).

Coupling:

- **Gauss-Seidel**, in an order derived from direct feedthrough (a component whose outputs
  depend on an input it receives comes after that input's source) or given explicitly. Within
  one base step each component sees the newest values: along a chain plant -> controller the
  controller's output at t + h is computed from the plant's state at t + h, with no delay.
- **Jacobi**: every component takes its inputs from the values at t, so each connection adds
  one step of delay.

Multi-rate: a component with ``step_multiple = m`` steps every m base steps and its outputs
become visible at the end of its own step. A component without direct feedthrough (a plant)
takes its inputs at the start of its step and holds them; one with direct feedthrough (a
controller) is stepped when its step ends, so with Gauss-Seidel it samples its inputs at that
instant and acts as a zero-delay sampled controller of period m * step.

Speed: a single-rate Gauss-Seidel run of FMUs (the usual case) is stepped by a compiled
pass (:mod:`cosim.native`) that makes the FMI calls from C, many base steps per call from
Python, with the same values and call order as the Python pass; every other case, and any
machine without a C compiler, uses the Python pass.

Every instance is freed whatever happens; a failed run raises :class:`StepFailedError`
carrying the samples up to the last good communication point.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .builtin import BUILTIN_PREFIX, resolve_builtin
from .component import Component, open_fmu_component
from .errors import ComponentError, ConnectionCheckError, StepFailedError, SystemDescriptionError, did_you_mean
from .result import SimulationResult
from .system import ConnectionSpec, SystemSpec

__all__ = ["Master", "derive_order", "time_grid_length"]

_TYPE_GROUPS = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}
_SETTABLE = {"parameter", "input"}


# Base steps per compiled call (about 15 ms of the force-controlled hopper): Python gets control
# back often enough for a progress bar and for Ctrl-C (which C code never sees), rarely enough
# to cost nothing measurable.
_COMPILED_BLOCK = 512


def time_grid_length(start: float, stop: float, step: float) -> int:
    """Number of steps N so that ``start + N * step`` reaches ``stop`` (the last may be shorter)."""
    ratio = (stop - start) / step
    steps = math.ceil(ratio - 1e-9 * max(1.0, ratio))
    return max(steps, 1)


@dataclass
class _Wiring:
    """What one component needs per step: which published values feed which inputs."""

    component: Component
    multiple: int
    outputs: list[str]
    inputs: list[str] = field(default_factory=list)
    sources: list[tuple[str, int, float, float, bool]] = field(default_factory=list)  # instance, index, factor, offset, scaled
    steps_at_end: bool = False
    real_positions: list[int] = field(default_factory=list)
    read: Callable[[], list] | None = None
    write: Callable[[list], None] | None = None
    last_end: int = 0


def derive_order(components: dict[str, Component], connections: tuple[ConnectionSpec, ...], declared: list[str]) -> list[str]:
    """Gauss-Seidel order: a source comes before every component whose outputs depend on the
    input it feeds. Ties keep the declaration order.

    Raises
    ------
    SystemDescriptionError
        When direct feedthrough closes a loop (an algebraic loop; give the order explicitly).
    """
    after: dict[str, set[str]] = {name: set() for name in declared}
    for connection in connections:
        source, target = connection.source_instance, connection.target_instance
        if source == target:
            continue
        dependencies = components[target].output_dependencies()
        if any(deps is None or connection.target_variable in deps for deps in dependencies.values()):
            after[target].add(source)
    order: list[str] = []
    remaining = list(declared)
    while remaining:
        ready = [name for name in remaining if after[name] <= set(order)]
        if not ready:
            raise SystemDescriptionError(
                f"algebraic loop: {', '.join(remaining)} feed each other through direct feedthrough; "
                "give [experiment] order explicitly"
            )
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


class Master:
    """Drive a system of components over a time grid.

    Parameters
    ----------
    system : SystemSpec
        Components, connections, experiment. ``experiment.stop`` must be set.
    components : dict of str to Component, optional
        Ready-made components by instance name (tests use mocks); by default each FMU of the
        system is opened (``builtin:`` references are built when missing or stale).
    build_dir : Path, optional
        Where ``builtin:`` FMUs live.
    step_timeout : float, optional
        Per-step time limit [s] of one component's ``doStep``; past it the run stops. It
        interrupts Python code (pythonfmu FMUs, mocks); a native FMU stuck in C code cannot be
        interrupted inside the process.
    discard_retries : int
        On a Discard, restore every component and retry the step as 2, 4, ... sub-steps, up to
        this many halvings (needs canGetAndSetFMUstate everywhere and a single-rate system).
        0 (default) stops at the first Discard.
    stop_on_warning : bool
        Treat an FMI Warning as a failure. By default it is recorded in ``warnings`` and the
        run goes on.
    compiled : bool
        Step with the compiled pass where it applies (default). False keeps the Python pass,
        which gives the same numbers; ``stepping`` says which one runs.

    Raises
    ------
    SystemDescriptionError
        For unreadable FMUs or invalid start values.
    ConnectionCheckError
        For connections that do not type-check; every problem is listed.

    Examples
    --------
    >>> master = Master(load_system("cosim/systems/force.toml").with_experiment(stop=1.0))  # doctest: +SKIP
    >>> result = master.run()  # doctest: +SKIP
    """

    def __init__(self, system: SystemSpec, components: dict[str, Component] | None = None,
                 build_dir: Path | None = None, step_timeout: float | None = None, discard_retries: int = 0,
                 stop_on_warning: bool = False, compiled: bool = True) -> None:
        if step_timeout is not None and not (isinstance(step_timeout, (int, float)) and step_timeout > 0 and math.isfinite(step_timeout)):
            raise SystemDescriptionError(f"step_timeout = {step_timeout!r}: must be a finite number of seconds > 0")
        if isinstance(discard_retries, bool) or not isinstance(discard_retries, int) or discard_retries < 0:
            raise SystemDescriptionError(f"discard_retries = {discard_retries!r}: must be an integer >= 0")
        self.step_timeout, self.discard_retries, self.stop_on_warning = step_timeout, discard_retries, stop_on_warning
        if system.experiment.stop is None:
            raise SystemDescriptionError(f"{system.source}: no stop time (set [experiment] stop or pass one)")
        self.system = system
        self.warnings: list[str] = []
        self.components = components if components is not None else self._open(system, build_dir)
        self._check_start_values()
        self._check_connections()
        declared = [c.name for c in system.components]
        if system.experiment.order is not None:
            order = list(system.experiment.order)
            if sorted(order) != sorted(declared):
                raise SystemDescriptionError(
                    f"{system.source}: [experiment] order {order!r} must list each instance once: {', '.join(declared)}"
                )
            self.order = order
        else:
            self.order = derive_order(self.components, system.connections, declared)
        experiment = system.experiment
        self.start, self.stop, self.step_size = float(experiment.start), float(experiment.stop), float(experiment.step)
        self.coupling = experiment.coupling
        self.steps = time_grid_length(self.start, self.stop, self.step_size)
        self.index = 0
        self._initialized = False
        self._closed = False
        self._instantiated: list[Component] = []
        self._published: dict[str, list] = {}
        self._pending: dict[str, tuple[int, list]] = {}
        self._table = np.zeros((0, 0))
        self._filled = 0
        self._wiring: dict[str, _Wiring] = {}
        self._fast_pass = None
        self._use_compiled = compiled
        self._compiled = None
        self.stepping = "python"
        """``compiled`` or ``python``: which pass steps the run (known after :meth:`initialize`)."""
        if discard_retries:
            problems = [f"{c.name} cannot save its state (canGetAndSetFMUstate)" for c in self.components.values() if not c.can_save_state]
            problems += [f"{c.name} has step_multiple {c.step_multiple}" for c in system.components if c.step_multiple != 1]
            if problems:
                raise SystemDescriptionError(["discard retries need every component to save its state in a single-rate system: "
                                              + "; ".join(problems)])

    # -- construction and checks -----------------------------------------------------------
    @staticmethod
    def _open(system: SystemSpec, build_dir: Path | None) -> dict[str, Component]:
        components, problems = {}, []
        for spec in system.components:
            reference = system.resolve_fmu(spec)
            try:
                path = resolve_builtin(reference, build_dir) if reference.startswith(BUILTIN_PREFIX) else Path(reference)
                components[spec.name] = open_fmu_component(spec.name, path)
            except SystemDescriptionError as error:
                problems += [f"{system.source}: component {spec.name!r}: {p}" for p in error.problems]
        if problems:
            raise SystemDescriptionError(problems)
        return components

    def _check_start_values(self) -> None:
        problems = []
        for spec in self.system.components:
            variables = self.components[spec.name].variables
            for name, value in spec.start.items():
                where = f"{self.system.source}: start value {spec.name}.{name} = {value!r}"
                info = variables.get(name)
                if info is None:
                    problems.append(f"{where}: {spec.name} has no variable {name!r}{did_you_mean(name, variables)}")
                    continue
                if info.causality not in _SETTABLE:
                    problems.append(f"{where}: {name} is an {info.causality}, only parameters and inputs take start values")
                    continue
                kind = _TYPE_GROUPS.get(info.type)
                ok = (
                    (kind == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value))
                    or (kind == "Integer" and isinstance(value, int) and not isinstance(value, bool))
                    or (kind == "Boolean" and isinstance(value, bool))
                    or (kind == "String" and isinstance(value, str))
                )
                if not ok:
                    problems.append(f"{where}: {name} is {info.type}; the value does not fit")
        if problems:
            raise SystemDescriptionError(problems)

    def _check_connections(self) -> None:
        problems, fed = [], {}
        source = self.system.source
        for connection in self.system.connections:
            where = f"{source}: connection {connection.source} -> {connection.target}"
            ends = []
            for role, instance, variable, causality in (
                ("from", connection.source_instance, connection.source_variable, "output"),
                ("to", connection.target_instance, connection.target_variable, "input"),
            ):
                component = self.components.get(instance)
                if component is None:
                    problems.append(f"{where}: unknown instance {instance!r}{did_you_mean(instance, self.components)}")
                    ends.append(None)
                    continue
                info = component.variables.get(variable)
                if info is None:
                    problems.append(f"{where}: {instance} has no variable {variable!r}{did_you_mean(variable, component.variables)}")
                    ends.append(None)
                    continue
                if info.causality != causality:
                    problems.append(f"{where}: {instance}.{variable} is an {info.causality}, a connection goes {role} an {causality}")
                ends.append(info)
            out, into = ends
            if out is not None and into is not None:
                kinds = (_TYPE_GROUPS.get(out.type), _TYPE_GROUPS.get(into.type))
                if kinds[0] != kinds[1]:
                    problems.append(f"{where}: type {out.type} does not match {into.type}")
                elif kinds[0] == "String":
                    problems.append(f"{where}: String variables cannot be connected")
                scaled = connection.factor != 1.0 or connection.offset != 0.0
                if scaled and kinds[0] != "Real":
                    problems.append(f"{where}: factor and offset apply to Real connections only, not {out.type}")
                if out.unit and into.unit and out.unit != into.unit and not scaled:
                    problems.append(f"{where}: unit {out.unit} does not match {into.unit}; give factor/offset to convert")
            if connection.target in fed:
                problems.append(f"{where}: {connection.target} already has a source, {fed[connection.target]}")
            fed.setdefault(connection.target, connection.source)
        for name, component in self.components.items():
            for info in component.variables.values():
                if info.causality == "input" and f"{name}.{info.name}" not in fed:
                    self.warnings.append(f"{source}: input {name}.{info.name} is not connected; it keeps its start value")
        if problems:
            raise ConnectionCheckError(problems)

    # -- time -------------------------------------------------------------------------------
    def time_at(self, index: int) -> float:
        """Time of sample ``index`` [s]: ``start + index * step``, the stop time at the end."""
        return self.stop if index >= self.steps else self.start + index * self.step_size

    @property
    def time(self) -> float:
        """Current time [s]."""
        return self.time_at(self.index)

    # -- life cycle -------------------------------------------------------------------------
    def initialize(self) -> None:
        """Instantiate, set start values, initialize, and settle the values at the start time."""
        if self._initialized:
            raise RuntimeError("Master.initialize called twice")
        try:
            self._initialize()
        except BaseException:
            self.close()
            raise

    def _initialize(self) -> None:
        for spec in self.system.components:
            component = self.components[spec.name]
            component.instantiate()
            self._instantiated.append(component)
        for spec in self.system.components:
            component = self.components[spec.name]
            numeric = {k: v for k, v in spec.start.items() if _TYPE_GROUPS[component.variables[k].type] != "String"}
            if numeric:
                component.writer(list(numeric))(list(numeric.values()))
            for name, value in spec.start.items():
                if name not in numeric:
                    component.set_string(name, value)
        for component in self.components.values():
            component.setup(self.start, self.stop)
        for component in self.components.values():
            component.exit_initialization()
        self._wire()
        for name, wiring in self._wiring.items():
            self._published[name] = wiring.read()
        # Settle the start values along the order, so feedthrough outputs see their inputs.
        for name in self.order:
            wiring = self._wiring[name]
            if wiring.inputs:
                wiring.write(self._input_values(wiring, self._published))
                self._published[name] = wiring.read()
        self._fast_pass = self._python_single_rate_pass()
        self._compiled = self._compiled_pass() if self._use_compiled else None
        self.stepping = "compiled" if self._compiled is not None else "python"
        width = 1 + sum(len(w.outputs) for w in self._wiring.values())
        self._table = np.empty((min(self.steps + 1, 4096), width))
        self._initialized = True
        self._record()

    def _wire(self) -> None:
        by_target: dict[str, list[ConnectionSpec]] = {}
        for connection in self.system.connections:
            by_target.setdefault(connection.target_instance, []).append(connection)
        # Outputs grouped by type (Real, Integer, Boolean), declaration order within: a read is
        # then one slice copy per FMI call.
        rank = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2, "String": 3}
        outputs = {
            name: sorted((v.name for v in c.variables.values() if v.causality == "output"),
                         key=lambda n, c=c: rank.get(c.variables[n].type, 4))
            for name, c in self.components.items()
        }
        for spec in self.system.components:
            component = self.components[spec.name]
            wiring = _Wiring(component, spec.step_multiple, outputs[spec.name])
            dependencies = component.output_dependencies()
            for connection in by_target.get(spec.name, []):
                wiring.inputs.append(connection.target_variable)
                index = outputs[connection.source_instance].index(connection.source_variable)
                scaled = connection.factor != 1.0 or connection.offset != 0.0
                wiring.sources.append((connection.source_instance, index, connection.factor, connection.offset, scaled))
                if any(deps is None or connection.target_variable in deps for deps in dependencies.values()):
                    wiring.steps_at_end = True
            wiring.real_positions = [i for i, name in enumerate(wiring.outputs) if component.variables[name].type == "Real"]
            wiring.read = component.reader(wiring.outputs)
            wiring.write = component.writer(wiring.inputs) if wiring.inputs else None
            self._wiring[spec.name] = wiring

    @staticmethod
    def _input_values(wiring: _Wiring, published: dict[str, list]) -> list:
        return [
            published[instance][index] * factor + offset if scaled else published[instance][index]
            for instance, index, factor, offset, scaled in wiring.sources
        ]

    def _step_component(self, name: str, wiring: _Wiring, begin: int, end: int, values: dict[str, list]) -> list:
        start = self.time_at(begin)
        outputs = self._do_step(name, wiring, start, self.time_at(end) - start, values)
        wiring.last_end = end
        return outputs

    def _do_step(self, name: str, wiring: _Wiring, start: float, length: float, values: dict[str, list]) -> list:
        """Set inputs, step one component, read and check its outputs."""
        if wiring.write is not None:
            wiring.write(self._input_values(wiring, values))
        component = wiring.component
        status = self._timed_step(component, start, length) if self.step_timeout else component.do_step(start, length)
        if status == 1:
            self._record_warning(name, wiring, start)
        outputs = wiring.read()
        # One sum finds any NaN or infinity among the Reals (an overflowing sum is re-checked).
        if not math.isfinite(sum([outputs[i] for i in wiring.real_positions])):
            self._fail_non_finite(name, wiring, start, outputs)
        return outputs

    def _timed_step(self, component: Component, start: float, length: float) -> int:
        """``do_step`` under a wall-clock limit (SIGALRM in the main thread)."""
        import signal
        import threading

        if threading.current_thread() is not threading.main_thread():
            return component.do_step(start, length)
        expired = []

        def alarm(signum, frame):
            expired.append(True)
            raise TimeoutError

        previous = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, self.step_timeout)
        try:
            return component.do_step(start, length)
        except (TimeoutError, ComponentError) as error:
            if expired:
                raise ComponentError(component.name, "doStep", start,
                                     f"no answer within the per-step limit of {self.step_timeout!r} s", None,
                                     component.log_messages()) from None
            raise error
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)

    def step(self) -> float:
        """Advance one base step; returns the new time [s]."""
        if not self._initialized or self._closed:
            raise RuntimeError("Master.step needs an initialized, open master")
        if self.index >= self.steps:
            raise RuntimeError(f"Master.step: already at the stop time {self.stop!r} s")
        if self._compiled is not None:
            self._run_compiled(1)
            return self.time
        if self.discard_retries:
            self._step_with_retries()
        elif self._fast_pass is not None:
            start = self.start + self.index * self.step_size
            self._fast_pass(start, self.time_at(self.index + 1) - start)
        else:
            self._iterate(self.index)
        self.index += 1
        self._record()
        return self.time

    def _iterate(self, n: int) -> None:
        """One base step of the coupling algorithm, from sample n to n + 1."""
        final = self.steps
        if self.coupling == "jacobi":
            snapshot = {name: list(values) for name, values in self._published.items()}
            for spec in self.system.components:
                wiring = self._wiring[spec.name]
                if n % wiring.multiple == 0:
                    end = min(n + wiring.multiple, final)
                    self._pending[spec.name] = (end, self._step_component(spec.name, wiring, n, end, snapshot))
        else:
            for name in self.order:
                wiring = self._wiring[name]
                if wiring.steps_at_end:
                    if (n + 1) % wiring.multiple == 0 or n + 1 == final:
                        self._published[name] = self._step_component(name, wiring, wiring.last_end, n + 1, self._published)
                elif n % wiring.multiple == 0:
                    end = min(n + wiring.multiple, final)
                    outputs = self._step_component(name, wiring, n, end, self._published)
                    if end == n + 1:
                        self._published[name] = outputs
                    else:
                        self._pending[name] = (end, outputs)
        for name, (end, outputs) in list(self._pending.items()):
            if end == n + 1:
                self._published[name] = outputs
                del self._pending[name]

    def _python_single_rate_pass(self):
        """For single-rate Gauss-Seidel without time limit (the usual run), one closure per base
        step that does exactly what :meth:`_iterate` does, with every lookup hoisted out of the
        loop. It is the Python pass of such runs, and the reference the compiled pass matches."""
        if self.coupling != "gauss-seidel" or self.step_timeout or any(w.multiple != 1 for w in self._wiring.values()):
            return None
        published = self._published
        plan = []
        for name in self.order:
            wiring = self._wiring[name]
            sources = [(published, instance, index, factor, offset, scaled)
                       for instance, index, factor, offset, scaled in wiring.sources]
            plan.append((name, wiring, wiring.write, wiring.component.do_step, wiring.read, wiring.real_positions, sources))
        record_warning = self._record_warning
        fail_non_finite = self._fail_non_finite
        isfinite = math.isfinite

        def single_rate_pass(start: float, length: float) -> None:
            for name, wiring, write, do_step, read, reals, sources in plan:
                if write is not None:
                    write([p[i][k] * f + o if scaled else p[i][k] for p, i, k, f, o, scaled in sources])
                if do_step(start, length) == 1:
                    record_warning(name, wiring, start)
                outputs = read()
                if not isfinite(sum([outputs[i] for i in reals])):
                    fail_non_finite(name, wiring, start, outputs)
                published[name] = outputs
                wiring.last_end = self.index + 1

        return single_rate_pass

    def _record_warning(self, name: str, wiring: _Wiring, start: float) -> None:
        messages = wiring.component.log_messages()
        if self.stop_on_warning:
            raise ComponentError(name, "doStep", start, "returned fmi2Warning (stop_on_warning)", 1, messages)
        self.warnings.append(f"{name}: doStep returned fmi2Warning at t = {start!r} s" + (f": {messages[-1]}" if messages else ""))

    def _fail_non_finite(self, name: str, wiring: _Wiring, start: float, outputs: list) -> None:
        bad = [f"{wiring.outputs[i]} = {outputs[i]!r}" for i in wiring.real_positions if not math.isfinite(outputs[i])]
        if bad:
            raise ComponentError(name, "doStep", start, "non-finite output after the step: " + ", ".join(bad), None,
                                 wiring.component.log_messages())

    def _single_rate_pass(self, start: float, length: float) -> None:
        """One step of every component over ``[start, start + length]`` (single-rate systems)."""
        if self.coupling == "jacobi":
            snapshot = {name: list(values) for name, values in self._published.items()}
            fresh = {}
            for spec in self.system.components:
                fresh[spec.name] = self._do_step(spec.name, self._wiring[spec.name], start, length, snapshot)
            self._published.update(fresh)
        else:
            for name in self.order:
                self._published[name] = self._do_step(name, self._wiring[name], start, length, self._published)

    def _step_with_retries(self) -> None:
        """A base step that, on a Discard, restores everything and retries as 2, 4 ... sub-steps."""
        start, end = self.time_at(self.index), self.time_at(self.index + 1)
        saved = {name: c.save_state() for name, c in self.components.items()}
        published = {name: list(values) for name, values in self._published.items()}
        try:
            for level in range(self.discard_retries + 1):
                pieces = 2**level
                try:
                    for piece in range(pieces):
                        a = start + (end - start) * piece / pieces
                        b = end if piece == pieces - 1 else start + (end - start) * (piece + 1) / pieces
                        self._single_rate_pass(a, b - a)
                    if level:
                        self.warnings.append(f"t = {start!r} s: step retried as {pieces} sub-steps after a Discard")
                    return
                except ComponentError as error:
                    if error.status != 2 or level == self.discard_retries:
                        raise
                    for name, component in self.components.items():
                        component.restore_state(saved[name])
                    self._published = {name: list(values) for name, values in published.items()}
        finally:
            for name, component in self.components.items():
                try:
                    component.discard_state(saved[name])
                except ComponentError:
                    pass

    def run_until(self, time: float, progress: Callable[[float], None] | None = None) -> float:
        """Step while the next sample is at or before ``time`` [s]; returns the time reached.

        ``progress`` is called with the fraction done after each step (after each block of
        512 steps with the compiled pass); an exception it raises stops the run between two
        steps.
        """
        limit = time + 1e-12 * max(1.0, abs(time))
        if self._compiled is not None and not self._closed:
            # The last sample at or before the limit (time_at is increasing in the index).
            last = bisect.bisect_right(range(self.index + 1, self.steps + 1), limit, key=self.time_at) + self.index
            while self.index < last:
                self._run_compiled(min(_COMPILED_BLOCK, last - self.index))
                if progress is not None:
                    progress(self.index / self.steps)
            return self.time
        while self.index < self.steps and self.time_at(self.index + 1) <= limit:
            self.step()
            if progress is not None:
                progress(self.index / self.steps)
        return self.time

    # -- compiled pass ------------------------------------------------------------------------
    def _compiled_pass(self):
        """The compiled pass for this system, or None where it does not apply (the reasons:
        Jacobi, multi-rate, a step timeout or discard retries, a component without raw FMI
        entry points or exchanging 64-bit integers, no C compiler)."""
        from . import native
        from .native.gauss_seidel import CompiledPass

        if self._fast_pass is None or self.discard_retries:
            return None
        declared = [spec.name for spec in self.system.components]
        calls = [self._wiring[name].component.native_calls(self._wiring[name].outputs, self._wiring[name].inputs)
                 for name in declared]
        if any(call is None for call in calls):
            return None
        library = native.load()
        if library is None:
            return None
        kinds = [[_TYPE_GROUPS[self._wiring[name].component.variables[v].type] for v in self._wiring[name].outputs]
                 for name in declared]
        sources = [[(declared.index(instance), index, factor, offset, scaled)
                    for instance, index, factor, offset, scaled in self._wiring[name].sources] for name in declared]
        return CompiledPass(library, calls, kinds, sources, [declared.index(name) for name in self.order])

    def _run_compiled(self, count: int) -> None:
        """``count`` base steps with the compiled pass; failures and warnings as in the Python pass."""
        from .native.gauss_seidel import DONE, WARNING

        compiled = self._compiled
        declared = [spec.name for spec in self.system.components]
        for index, name in enumerate(declared):
            compiled.publish(index, self._published[name])
        while count > 0:
            report = compiled.run(self.start, self.step_size, self.stop, self.steps, self.index, count,
                                  self.stop_on_warning, self._reserve(count))
            self.index += report.steps
            self._filled += report.steps
            count -= report.steps
            if report.code not in (DONE, WARNING) or (report.code == WARNING and self.stop_on_warning):
                self._compiled_failure(report, declared)
            for index, name in enumerate(declared):
                self._published[name] = compiled.published(index)
                self._wiring[name].last_end = self.index
                self._wiring[name].component.stepped_natively(self.time)
            if report.code == WARNING:  # recorded after the step it happened in, in order
                start = self.start + (self.index - 1) * self.step_size
                for name in sorted((declared[i] for i in compiled.warned()), key=self.order.index):
                    self._record_warning(name, self._wiring[name], start)

    def _compiled_failure(self, report, declared: list[str]) -> None:
        """Raise what the Python pass raises for the failure ``report`` describes, leaving the
        components and published values as it leaves them: inside step ``self.index``, the
        components before the failing one have stepped and published, the others have not."""
        from .native.gauss_seidel import CALL_NAMES, FAILED, NON_FINITE, TERMINATE

        compiled = self._compiled
        start, end = self.start + self.index * self.step_size, self.time_at(self.index + 1)
        failing = declared[report.component]
        call = CALL_NAMES[report.call]
        last_row, column = self._table[self._filled - 1], 1
        for index, name in enumerate(declared):
            width = len(self._wiring[name].outputs)
            stepped = self.order.index(name) < self.order.index(failing)
            self._published[name] = (compiled.published(index) if stepped
                                     else compiled.typed(index, last_row[column:column + width].tolist()))
            column += width
            # The failing component's clock moved on if its doStep itself went through.
            moved = stepped or (name == failing and report.code != TERMINATE and (report.code != FAILED or call == "get"))
            self._wiring[name].component.stepped_natively(end if moved else start)
            if stepped:
                self._wiring[name].last_end = self.index + 1
        wiring = self._wiring[failing]
        if report.code == FAILED:
            raise wiring.component.call_failed(call, report.status)
        if report.code == TERMINATE:
            raise wiring.component.termination_requested(report.status)
        if report.code == NON_FINITE:
            self._fail_non_finite(failing, wiring, start, compiled.published(report.component))
        self._record_warning(failing, wiring, start)  # a warning with stop_on_warning: raises
        raise AssertionError(f"the compiled pass stopped with code {report.code} and no failure")

    def _reserve(self, count: int) -> np.ndarray:
        """Room for ``count`` more rows in the result table, as a view to fill."""
        needed = self._filled + count
        if needed > len(self._table):
            grown = np.empty((min(max(needed, 2 * len(self._table)), self.steps + 1), self._table.shape[1]))
            grown[:self._filled] = self._table[:self._filled]
            self._table = grown
        return self._table[self._filled:needed]

    def run(self, progress: Callable[[float], None] | None = None) -> SimulationResult:
        """Initialize, step to the stop time, terminate and free; returns the whole result.

        Raises
        ------
        StepFailedError
            When a component fails; its ``result`` holds the samples up to the failure, marked
            incomplete. All instances are freed either way.
        """
        try:
            if not self._initialized:
                self.initialize()
            self.run_until(self.stop, progress)
            self.terminate()
        except ComponentError as error:
            raise StepFailedError(error, self.result()) from error
        finally:
            self.close()
        return self.result()

    def terminate(self) -> None:
        """Terminate every instance (before :meth:`close`)."""
        for component in self._instantiated:
            component.terminate()

    def close(self) -> None:
        """Free every instance; safe to call more than once and after any failure."""
        if self._closed:
            return
        self._closed = True
        errors = []
        for component in self._instantiated:
            try:
                component.free()
            except Exception as error:  # keep freeing the others
                errors.append(f"{component.name}: {error}")
        self._instantiated = []
        if errors:
            self.warnings.append("freeing instances: " + "; ".join(errors))

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- values -----------------------------------------------------------------------------
    def _split(self, reference: str) -> tuple[Component, str]:
        instance, _, variable = reference.partition(".")
        component = self.components.get(instance)
        if component is None:
            raise SystemDescriptionError(f"{reference!r}: unknown instance {instance!r}{did_you_mean(instance, self.components)}")
        if variable not in component.variables:
            raise SystemDescriptionError(f"{reference!r}: {instance} has no variable {variable!r}{did_you_mean(variable, component.variables)}")
        return component, variable

    def get(self, reference: str):
        """Current value of ``instance.variable`` read from the component."""
        component, variable = self._split(reference)
        return component.reader([variable])()[0]

    def set(self, reference: str, value) -> None:
        """Set ``instance.variable`` on the component now (a connection overwrites it at the next step)."""
        component, variable = self._split(reference)
        component.writer([variable])([value])

    # -- results ----------------------------------------------------------------------------
    def _record(self) -> None:
        row = [self.time]
        for spec in self.system.components:
            row.extend(self._published[spec.name])
        self._reserve(1)[0] = row
        self._filled += 1

    def column_names(self) -> list[str]:
        """``instance.variable`` for every recorded output, in column order."""
        return [f"{spec.name}.{name}" for spec in self.system.components for name in self._wiring[spec.name].outputs]

    def result(self) -> SimulationResult:
        """The samples so far; ``complete`` once the stop time is reached."""
        if not self._filled:
            return SimulationResult(np.zeros(0), {}, [], False, {})
        data = self._table[:self._filled].copy()
        columns = {name: data[:, i + 1] for i, name in enumerate(self.column_names())}
        metadata = {"coupling": self.coupling, "step_size": self.step_size, "order": list(self.order),
                    "warnings": list(self.warnings), "stepping": self.stepping}
        return SimulationResult(data[:, 0], columns, [], self.index >= self.steps, metadata)
