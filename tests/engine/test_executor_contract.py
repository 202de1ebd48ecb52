"""Every executor of every coupling under their written contracts, driven without a Master.

A run state is made by hand from wired mock components that have raw FMI entry points (so that
the compiled executor can drive them too), then advanced in pieces by each executor that admits
the coupling: each gives the general executor's rows, published values and step ends bit for
bit, and each ``advance`` does exactly the steps it is asked. An executor that does not admit a
coupling refuses it, by the coupling's name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.native_mocks import CallbackComponent

from cosim.engine.coupling import COUPLINGS, coupling_named
from cosim.engine.coupling.error_estimate import ErrorEstimate
from cosim.engine.coupling.gauss_seidel import GaussSeidel
from cosim.engine.coupling.iterative import Iterative
from cosim.engine.coupling.jacobi import Jacobi
from cosim.engine.coupling.step_control import StepControl, StepControlled
from cosim.engine.master import Master
from cosim.engine.recorder import Recorder
from cosim.engine.stepping import native
from cosim.engine.stepping.compiled import compiled_executor
from cosim.engine.stepping.general import GeneralExecutor
from cosim.engine.stepping.ports import input_values, wire
from cosim.engine.stepping.retries import RetryingExecutor
from cosim.engine.stepping.single_rate import HoistedExecutor, hoisted_applies
from cosim.engine.stepping.state import RunState
from cosim.errors import ComponentError, SystemDescriptionError
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec

STEP, STOP = 0.013, 1.0  # 77 base steps, the last one shortened to land on the stop time
PIECES = (3, 1, 30, 43)  # advance calls: odd lengths, across macro steps


def parts():
    """A plant (no feedthrough) and a feedthrough controller in a loop, with a clock: the
    hopper's shape, with a coupling error that step control sees."""
    plant = CallbackComponent("plant", inputs=["torque"], outputs={"x": lambda t, u: math.sin(7.0 * t) + 0.3 * u["torque"]})
    controller = CallbackComponent("controller", inputs=["x", "t"], outputs={"torque": lambda t, u: -2.0 * u["x"] + 0.1 * u["t"]},
                                   feedthrough=True)
    clock = CallbackComponent("clock", outputs={"t": lambda t, u: t})
    return [clock, plant, controller]


def run_state(multiples=None) -> RunState:
    """The system wired and its start values settled as the Master settles them."""
    components = parts()
    multiples = multiples or {}
    specs = tuple(ComponentSpec(c.name, "mock", {}, multiples.get(c.name, 1)) for c in components)
    connections = (ConnectionSpec("plant.x", "controller.x"), ConnectionSpec("clock.t", "controller.t"),
                   ConnectionSpec("controller.torque", "plant.torque"))
    system = SystemSpec(specs, connections, Experiment(0.0, STOP, STEP, "gauss-seidel", None))
    by_name = {c.name: c for c in components}
    for component in components:
        component.instantiate()
        component.setup(0.0, STOP)
        component.exit_initialization()
    ports = wire(system, by_name)
    published = {name: port.read() for name, port in ports.items()}
    settled = {}
    for name in ["clock", "plant", "controller"]:
        port = ports[name]
        if port.inputs:
            settled[name] = input_values(port, published)
            port.write(settled[name])
            published[name] = port.read()
    columns = [f"{name}.{output}" for name, port in ports.items() for output in port.outputs]
    steps = math.ceil(STOP / STEP - 1e-9)
    state = RunState(ports, ["clock", "plant", "controller"], 0.0, STOP, STEP, steps, Recorder(columns, steps + 1), [],
                     published=published)
    state.settled = settled  # what the compiled executor counts as held (a test's note, not the state's)
    return state


# Every coupling: the registered ones by name, and the two algorithms over Gauss-Seidel and Jacobi.
CASES = {
    "gauss-seidel": lambda state: GaussSeidel(state, []),
    "jacobi": lambda state: Jacobi(state, []),
    "iterative": lambda state: Iterative(state, []),
    "error-estimate/gauss-seidel": lambda state: ErrorEstimate(GaussSeidel(state, []), state),
    "error-estimate/jacobi": lambda state: ErrorEstimate(Jacobi(state, []), state),
    "step-control/gauss-seidel": lambda state: StepControlled(GaussSeidel(state, []), state, StepControl(0.3, 8), list(state.ports)),
    "step-control/jacobi": lambda state: StepControlled(Jacobi(state, []), state, StepControl(0.3, 8), list(state.ports)),
}


def executor(kind: str, state: RunState, coupling):
    """The executor ``kind`` of ``coupling`` on ``state``, or the reason it refuses the coupling."""
    if kind == "general":
        return GeneralExecutor(coupling), None
    if kind == "hoisted":
        return (HoistedExecutor(state), None) if hoisted_applies(state, coupling) else (None, "not hoistable")
    if kind == "retrying":
        return (RetryingExecutor(coupling, 2), None) if coupling.sub_steps else (None, "no sub-steps")
    return compiled_executor(state, state.settled, coupling)


def prepared(case: str, multiples=None):
    state = run_state(multiples)
    coupling = CASES[case](state)
    if coupling.columns:
        state.recorder = Recorder(state.recorder.columns + list(coupling.columns), state.steps + 1)
    state.append(coupling.start_row(state))
    return state, coupling


def advanced(state: RunState, stepper, pieces=PIECES) -> RunState:
    for count in pieces:
        before = state.index
        stepper.advance(state, count)
        assert state.index == before + count, f"advance({count}) from {before} reached {state.index}"
        assert state.recorder.filled == state.index + 1
    return state


def rows(state: RunState) -> np.ndarray:
    return state.recorder.table[:state.recorder.filled].copy()


def test_the_registry_names_every_coupling_once_and_refuses_others_with_the_nearest():
    assert list(COUPLINGS) == ["gauss-seidel", "jacobi", "iterative"]
    assert all(coupling_named(name).name == name for name in COUPLINGS)
    with pytest.raises(SystemDescriptionError, match=r"coupling = 'jacobbi': must be one of gauss-seidel, jacobi, iterative "
                                                     r"\(did you mean 'jacobi'\?\)"):
        coupling_named("jacobbi")


@pytest.mark.parametrize("case", CASES)
def test_the_general_executor_advances_exactly_the_steps_it_is_asked(case):
    state, coupling = prepared(case)
    advanced(state, GeneralExecutor(coupling))
    assert state.index == state.steps and list(rows(state)[:, 0]) == [state.time_at(n) for n in range(state.steps + 1)]
    assert all(port.last_end == state.steps for port in state.ports.values()) and state.pending == {}


@pytest.mark.parametrize("kind", ["hoisted", "retrying", "compiled"])
@pytest.mark.parametrize("case", CASES)
def test_every_executor_gives_the_general_executors_numbers_or_refuses_the_coupling_by_name(case, kind):
    if kind == "compiled" and native.load() is None:
        pytest.skip(f"compiled executor unavailable: {native.unavailable_reason()}")
    expected = advanced(*(lambda s, c: (s, GeneralExecutor(c)))(*prepared(case)))
    state, coupling = prepared(case)
    stepper, refusal = executor(kind, state, coupling)
    admits = {"hoisted": coupling.hoistable, "retrying": coupling.sub_steps,
              "compiled": coupling.compiled_scheme is not None}[kind]
    if not admits:
        assert stepper is None
        if kind == "compiled":  # said in the result's metadata: the coupling's own words
            assert refusal == coupling.python_reason and refusal.split(" (")[0] in ("the iterative coupling", "the error estimate",
                                                                                  "step control")
        return
    assert stepper is not None, refusal
    got = advanced(state, stepper)
    assert np.array_equal(rows(got), rows(expected))
    assert got.published == expected.published
    assert [p.last_end for p in got.ports.values()] == [p.last_end for p in expected.ports.values()]


@pytest.mark.parametrize("case", ["gauss-seidel", "jacobi"])
def test_multi_rate_runs_agree_between_the_general_and_compiled_executors(case):
    if native.load() is None:
        pytest.skip(f"compiled executor unavailable: {native.unavailable_reason()}")
    expected = advanced(*(lambda s, c: (s, GeneralExecutor(c)))(*prepared(case, {"plant": 4, "controller": 2})))
    state, coupling = prepared(case, {"plant": 4, "controller": 2})
    stepper, refusal = compiled_executor(state, state.settled, coupling)
    assert stepper is not None, refusal
    assert np.array_equal(rows(advanced(state, stepper)), rows(expected))


@pytest.mark.parametrize("inner", ["gauss-seidel", "jacobi"])
def test_step_control_makes_the_same_steps_in_aligned_blocks_as_in_one_call(inner):
    """Its macro steps never cross an advance call, so blocks that are a power of two no shorter
    than the longest macro step (the Master hands it such blocks) change nothing."""
    whole, coupling = prepared(f"step-control/{inner}")
    GeneralExecutor(coupling).advance(whole, whole.steps)
    assert coupling.rejected and max(coupling.multiples) > 1  # it does adapt, so a crossing would show
    blocks, coupling = prepared(f"step-control/{inner}")
    advanced(blocks, GeneralExecutor(coupling), [8] * (blocks.steps // 8) + [blocks.steps % 8])
    assert np.array_equal(rows(blocks), rows(whole))


def test_step_control_leaves_the_ports_multiples_alone_and_records_through_the_run_state():
    state, coupling = prepared("step-control/gauss-seidel")
    multiples = {name: port.multiple for name, port in state.ports.items()}
    for port in state.ports.values():
        step = port.component.do_step

        def checked(time, length, step=step):
            assert {name: p.multiple for name, p in state.ports.items()} == multiples
            return step(time, length)
        port.component.do_step = checked
    state.text_readers = [lambda: [repr(state.published["clock"][0])]]  # a text output: the clock's time, read at each row
    state.text_rows = []
    advanced(state, GeneralExecutor(coupling), [state.steps])
    times = [float(texts[0]) for texts in state.text_rows]
    assert times == list(rows(state)[1:, 1])  # every row's text read when its values were


def test_a_master_step_under_step_control_is_one_base_step():
    components = {c.name: c for c in parts()}
    system = SystemSpec(tuple(ComponentSpec(name, "mock") for name in components),
                        (ConnectionSpec("plant.x", "controller.x"), ConnectionSpec("clock.t", "controller.t"),
                         ConnectionSpec("controller.torque", "plant.torque")), Experiment(0.0, STOP, STEP, "gauss-seidel", None))
    master = Master(system, components, step_control=StepControl(1e-3, 8))
    master.initialize()
    master.step()
    assert master.index == 1 and master.state.recorder.filled == 2
    master.run_until(0.5)
    assert master.index == math.floor(0.5 / STEP + 1e-9)
    master.close()


def test_a_coupling_that_cannot_sub_step_is_refused_for_discard_retries_by_name():
    components = {c.name: c for c in parts()}
    system = SystemSpec(tuple(ComponentSpec(name, "mock") for name in components),
                        (ConnectionSpec("plant.x", "controller.x"), ConnectionSpec("controller.torque", "plant.torque")),
                        Experiment(0.0, STOP, STEP, "iterative", None))
    with pytest.raises(SystemDescriptionError, match="discard_retries = 1: the iterative coupling does not step over sub-steps"):
        Master(system, components, discard_retries=1)


def test_a_failure_leaves_the_state_at_the_last_complete_point():
    state, coupling = prepared("gauss-seidel")
    state.ports["controller"].component.fail_at = 4.5 * STEP
    with pytest.raises(ComponentError):
        GeneralExecutor(coupling).advance(state, state.steps)
    assert state.index == 5 and state.recorder.filled == 6  # rows 0..5; the step from sample 5 failed
    assert state.recorder.last_row()[0] == state.time_at(5)


@pytest.mark.parametrize("case", ["gauss-seidel", "jacobi"])
def test_multi_rate_outputs_wait_in_pending_until_their_step_ends(case):
    state, coupling = prepared(case, {"plant": 4})
    stepper = GeneralExecutor(coupling)
    stepper.advance(state, 1)
    assert "plant" in state.pending and state.pending["plant"][0] == 4
    stepper.advance(state, 3)
    assert "plant" not in state.pending and state.ports["plant"].last_end == 4
