"""The co-simulation master: life cycle, clock, get/set; it makes the run's coupling and picks
the executor that carries it out.

The checks and the order come from :mod:`cosim.system.wiring`, the couplings from
:mod:`cosim.engine.coupling` (one registry by name), the executors from
:mod:`cosim.engine.stepping`, the result table from :mod:`cosim.engine.recorder`.

Time is an integer clock: sample n is at ``start + n * step``; the last sample is the stop time
itself (when the step does not divide the interval, the last step is shortened to land on it).

Coupling (each a class of :mod:`cosim.engine.coupling`):

- **Gauss-Seidel**, in an order derived from direct feedthrough (a component whose outputs
  depend on an input it receives comes after that input's source) or given explicitly. Within
  one base step each component sees the newest values: along a chain plant -> controller the
  controller's output at t + h is computed from the plant's state at t + h, with no delay.
- **Jacobi**: every component takes its inputs from the values at t, so each connection adds
  one step of delay.
- **iterative**: Gauss-Seidel with each algebraic loop stepped again until it agrees.

Multi-rate: a component with ``step_multiple = m`` steps every m base steps and its outputs
become visible at the end of its own step. A component without direct feedthrough (a plant)
takes its inputs at the start of its step and holds them; one with direct feedthrough (a
controller) is stepped when its step ends, so with Gauss-Seidel it samples its inputs at that
instant and acts as a zero-delay sampled controller of period m * step.

Speed: a run of FMUs, Gauss-Seidel or Jacobi, single- or multi-rate, is carried out by the
compiled executor (:mod:`cosim.engine.stepping.compiled`) that makes the FMI calls from C, many
base steps per call from Python, with the same values and call order as the Python executor. A
per-step time limit, discard retries, String or Binary outputs, the couplings without a compiled
loop and a machine without a C compiler use a Python executor; the result's
``metadata["stepping"]`` says which ran, and why.

Every instance is freed whatever happens; a failed run raises :class:`StepFailedError`
carrying the samples up to the last good communication point.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cosim import interruption
from cosim.engine.coupling import Coupling, coupling_named
from cosim.engine.coupling.error_estimate import ErrorEstimate
from cosim.engine.coupling.step_control import StepControlled
from cosim.engine.recorder import Recorder
from cosim.engine.stepping.ports import Port, input_values, wire
from cosim.engine.stepping.retries import check_retries
from cosim.engine.stepping.selection import choose_executor
from cosim.engine.stepping.state import Executor, RunState
from cosim.errors import ComponentError, StepFailedError, SystemDescriptionError, TerminationRequested, did_you_mean
from cosim.fmi import Component
from cosim.result import SimulationResult
from cosim.system.spec import SystemSpec
from cosim.system.wiring import TYPE_GROUPS, algebraic_loops, check_system, expand_array_connections, expanded_start, open_components

__all__ = ["Master", "time_grid_length"]


def time_grid_length(start: float, stop: float, step: float) -> int:
    """Number of steps N so that ``start + N * step`` reaches ``stop`` (the last may be shorter)."""
    ratio = (stop - start) / step
    steps = math.ceil(ratio - 1e-9 * max(1.0, ratio))
    return max(steps, 1)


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
    error_estimate : bool
        Also carry the solution at half the step and record, per Real output, the estimated
        coupling error of the run as a column ``INSTANCE.OUTPUT:error``
        (:mod:`cosim.engine.coupling.error_estimate`); the run's own columns do not change.
    step_control : StepControl, optional
        Adapt the macro step to a tolerance on the coupling error (:mod:`cosim.engine.coupling.step_control`).
    stream : callable, optional
        Called once the columns are known, with their names (``time`` first) and whether the
        run has String or Binary outputs (which are kept, not streamed); it returns the
        function each block of rows (an array, rows × columns) is handed to as the run goes, or
        None to keep them. With one, memory stays flat however long the run, and
        :meth:`result` holds no rows (they went to the stream; :mod:`cosim.result_stream`).

    Raises
    ------
    SystemDescriptionError
        For an unknown coupling, unreadable FMUs or invalid start values.
    ConnectionCheckError
        For connections that do not type-check; every problem is listed.

    Examples
    --------
    >>> master = Master(load_system("cosim/system/shipped/force.toml").with_experiment(stop=1.0))  # doctest: +SKIP
    >>> result = master.run()  # doctest: +SKIP
    """

    def __init__(self, system: SystemSpec, components: dict[str, Component] | None = None,
                 build_dir: Path | None = None, step_timeout: float | None = None, discard_retries: int = 0,
                 stop_on_warning: bool = False, compiled: bool = True, error_estimate: bool = False, step_control=None,
                 stream: Callable[[list[str], bool], Callable | None] | None = None) -> None:
        if step_timeout is not None and not (isinstance(step_timeout, (int, float)) and step_timeout > 0 and math.isfinite(step_timeout)):
            raise SystemDescriptionError(f"step_timeout = {step_timeout!r}: must be a finite number of seconds > 0")
        if isinstance(discard_retries, bool) or not isinstance(discard_retries, int) or discard_retries < 0:
            raise SystemDescriptionError(f"discard_retries = {discard_retries!r}: must be an integer >= 0")
        self.step_timeout, self.discard_retries, self.stop_on_warning = step_timeout, discard_retries, stop_on_warning
        if system.experiment.stop is None:
            raise SystemDescriptionError(f"{system.source}: no stop time (set [experiment] stop or pass one)")
        self.coupling_class: type[Coupling] = coupling_named(system.experiment.coupling, f"{system.source}: [experiment] coupling")
        """The run's coupling (:mod:`cosim.engine.coupling`), looked up by the system's name for it."""
        self.components = components if components is not None else open_components(system, build_dir)
        self.system = system = expand_array_connections(system, self.components)
        self.order, self.warnings = check_system(system, self.components, self.coupling_class.loop_rule)
        self.loops = algebraic_loops(system, self.components) if self.coupling_class.loop_rule == "blocks" else []
        """The algebraic loops a coupling that steps them as blocks solves at each step (empty for the others)."""
        self.error_estimate, self.step_control, self.varying = error_estimate, step_control, []
        self._stream = stream
        multiples = {c.name: c.step_multiple for c in system.components}
        if step_control is not None:
            if error_estimate or discard_retries:
                raise SystemDescriptionError("--step-control estimates its own error: give it without --error-estimate "
                                             "and --discard-retries")
            self.varying = StepControlled.check(self.components, multiples, self.coupling_class)
        if error_estimate:
            ErrorEstimate.check(self.components, multiples, self.coupling_class)
            if discard_retries:
                raise SystemDescriptionError("--error-estimate and --discard-retries: the estimate steps every component over "
                                             "the whole step and two halves; give one of them")
        self.coupling_class.check(self.components, multiples, self.loops)
        if discard_retries and not self.coupling_class.sub_steps:
            raise SystemDescriptionError(f"discard_retries = {discard_retries}: the {self.coupling_class.name} coupling does not "
                                         f"step over sub-steps; retry a Gauss-Seidel or Jacobi run")
        fixed = [name for name, c in self.components.items() if c.capability("canHandleVariableCommunicationStepSize") is False]
        if discard_retries and fixed:
            raise SystemDescriptionError(f"discard_retries = {discard_retries}: retrying a step as sub-steps changes the step "
                                         f"size, which {', '.join(fixed)} cannot handle "
                                         f"(canHandleVariableCommunicationStepSize = false)")
        experiment = system.experiment
        self.start, self.stop, self.step_size = float(experiment.start), float(experiment.stop), float(experiment.step)
        self.coupling = experiment.coupling
        self.steps = time_grid_length(self.start, self.stop, self.step_size)
        self._initialized = False
        self._closed = False
        # Set when an FMU asked to end the simulation: {"instance": name, "time": last complete point [s]}.
        self.terminated_by: dict | None = None
        self._instantiated: list[Component] = []
        self.state: RunState | None = None
        """The run state the executor advances (:mod:`cosim.engine.stepping.state`; after :meth:`initialize`)."""
        self.algorithm: Coupling | None = None
        """The run's coupling, made for its run state (after :meth:`initialize`): the error
        estimate or step control over the named coupling when they are asked."""
        self.stepper: Executor | None = None
        """The executor that carries the coupling out (after :meth:`initialize`)."""
        self._use_compiled = compiled
        self.stepping = "python"
        """``compiled`` or ``python``: which executor steps the run (known after :meth:`initialize`)."""
        self.stepping_reason: str | None = None
        """Why a Python executor steps the run, when one does."""
        if discard_retries:
            check_retries(self.components, {c.name: c.step_multiple for c in system.components})

    # -- time -------------------------------------------------------------------------------
    def time_at(self, index: int) -> float:
        """Time of sample ``index`` [s]: ``start + index * step``, the stop time at the end."""
        return self.stop if index >= self.steps else self.start + index * self.step_size

    @property
    def index(self) -> int:
        """The current sample (0 before :meth:`initialize`)."""
        return self.state.index if self.state is not None else 0

    @property
    def time(self) -> float:
        """Current time [s]."""
        return self.time_at(self.index)

    @property
    def ports(self) -> dict[str, Port]:
        """The components as the passes see them (after :meth:`initialize`)."""
        return self.state.ports if self.state is not None else {}

    # -- life cycle -------------------------------------------------------------------------
    def initialize(self) -> None:
        """Instantiate, set up the experiment, set start values, initialize, and settle the values
        at the start time."""
        if self._initialized:
            raise RuntimeError("Master.initialize called twice")
        try:
            self._initialize()
        except BaseException:
            self.close()
            raise

    def tolerances(self) -> dict[str, float | None]:
        """The relative tolerance passed to each component at its setup: its own in the system,
        else the experiment's, else the FMU's default experiment's, else none."""
        experiment = self.system.experiment.tolerance
        return {spec.name: next((t for t in (spec.tolerance, experiment, self.components[spec.name].default_tolerance())
                                 if t is not None), None) for spec in self.system.components}

    def _initialize(self) -> None:
        for spec in self.system.components:
            component = self.components[spec.name]
            # Not broken by a Ctrl-C (pythonfmu's instantiation does not survive one), and
            # kept for freeing before the Ctrl-C is raised.
            with interruption.deferred():
                component.instantiate()
                self._instantiated.append(component)
        # As fmpy and libcosim do: the experiment first, then the start values (some tools' FMUs
        # reset every variable to its default in fmi2SetupExperiment), then initialization mode.
        tolerances = self.tolerances()
        for spec in self.system.components:
            self.components[spec.name].setup_experiment(self.start, self.stop, tolerances[spec.name])
        for spec in self.system.components:
            self._set_start_values(spec)
        for spec in self.system.components:
            self.components[spec.name].enter_initialization()
        for component in self.components.values():
            component.exit_initialization()
        ports = wire(self.system, self.components)
        published = {name: port.read() for name, port in ports.items()}
        # Settle the start values along the order, so feedthrough outputs see their inputs.
        settled = {}
        for name in self.order:
            port = ports[name]
            if port.inputs:
                settled[name] = input_values(port, published)
                port.write(settled[name])
                published[name] = port.read()
        columns = [f"{name}.{output}" for name, port in ports.items() for output in port.outputs]
        # String and Binary outputs: text columns read at every recorded point (the Python pass only).
        self.text_columns = [f"{name}.{text}" for name, port in ports.items() for text in port.texts]
        self.state = state = RunState(ports, list(self.order), self.start, self.stop, self.step_size, self.steps,
                                      Recorder(columns, self.steps + 1), self.warnings, self.stop_on_warning, self.step_timeout,
                                      published=published,
                                      text_readers=[port.read_texts for port in ports.values() if port.texts])
        self.algorithm = algorithm = self._make_algorithm(state)
        self.stepper, self.stepping_reason = choose_executor(state, settled, algorithm, self.discard_retries, self._use_compiled)
        self.stepping = "python" if self.stepping_reason is not None else "compiled"
        self._initialized = True
        state.append(algorithm.start_row(state))

    def _set_start_values(self, spec) -> None:
        """The system's start values of one component: the numbers in one call, then each text."""
        component = self.components[spec.name]
        start = expanded_start(spec.start, component)
        groups = {k: TYPE_GROUPS[component.variables[k].type] for k in start}
        numeric = {k: v for k, v in start.items() if groups[k] not in ("String", "Binary")}
        if numeric:
            component.writer(list(numeric))(list(numeric.values()))
        for name, value in start.items():
            if groups[name] == "String":
                component.set_string(name, value)
            elif groups[name] == "Binary":
                component.set_binary(name, bytes.fromhex(value))

    def _make_algorithm(self, state: RunState) -> Coupling:
        """The run's coupling for ``state`` (the error estimate or step control over it when
        asked), its own columns in the result table, and the stream the rows go to."""
        algorithm = self.coupling_class(state, self.loops)
        if self.error_estimate:
            algorithm = ErrorEstimate(algorithm, state)
        if self.step_control is not None:
            algorithm = StepControlled(algorithm, state, self.step_control, self.varying)
        if algorithm.columns:  # its own columns after the outputs', in the one table the Master owns
            state.recorder = Recorder(state.recorder.columns + list(algorithm.columns), self.steps + 1)
        if self._stream is not None:
            state.recorder.sink = self._stream(["time", *state.recorder.columns], bool(self.text_columns))
        return algorithm

    def step(self) -> float:
        """Advance one base step; returns the new time [s]."""
        if not self._initialized or self._closed:
            raise RuntimeError("Master.step needs an initialized, open master")
        if self.index >= self.steps:
            raise RuntimeError(f"Master.step: already at the stop time {self.stop!r} s")
        self.stepper.advance(self.state, 1)
        return self.time

    def run_until(self, time: float, progress: Callable[[float], None] | None = None) -> float:
        """Step while the next sample is at or before ``time`` [s]; returns the time reached.

        ``progress`` is called with the fraction done after each call into the executor (after
        each step with a Python executor, each block of 512 steps with the compiled one or step
        control); an exception it raises stops the run between two steps.
        """
        if not self._initialized or self._closed:
            raise RuntimeError("Master.run_until needs an initialized, open master")
        limit = time + 1e-12 * max(1.0, abs(time))
        state, block = self.state, self.stepper.block
        # The last sample at or before the limit (time_at is increasing in the index).
        last = bisect.bisect_right(range(state.index + 1, self.steps + 1), limit, key=self.time_at) + state.index
        while state.index < last:
            self.stepper.advance(state, min(block, last - state.index))
            if progress is not None:
                progress(state.index / self.steps)
        return self.time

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
            try:
                self.run_until(self.stop, progress)
            except TerminationRequested as request:
                # The standard's normal end: the samples up to the last communication point
                # every component completed are the whole result.
                self.terminated_by = {"instance": request.instance, "time": self.time}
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

    def __enter__(self) -> Master:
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
        if self.stepper is not None:
            self.stepper.inputs_changed()

    # -- results ----------------------------------------------------------------------------
    def column_names(self) -> list[str]:
        """``instance.variable`` for every recorded output, in column order."""
        return list(self.state.recorder.columns) if self.state is not None else []

    def result(self) -> SimulationResult:
        """The samples so far; ``complete`` once the stop time is reached."""
        if self.state is None:
            return Recorder([], 0).result(False, {})
        metadata = {"coupling": self.coupling, "step_size": self.step_size, "order": list(self.order),
                    "tolerances": self.tolerances(), "warnings": list(self.warnings),
                    "stepping": self.stepping if self.stepping_reason is None else f"python: {self.stepping_reason}"}
        if self.terminated_by is not None:
            metadata["terminated_by"] = dict(self.terminated_by)
        if self.algorithm is not None:
            metadata.update(self.algorithm.metadata())
        result = self.state.recorder.result(self.index >= self.steps or self.terminated_by is not None, metadata)
        for position, name in enumerate(self.text_columns):
            result.columns[name] = np.array([row[position] for row in self.state.text_rows[:len(result.time)]], dtype=object)
        return result
