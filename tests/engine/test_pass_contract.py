"""Every stepping pass under its contract, driven without a Master: a RunState made by hand
from wired mock components, advanced by each pass, gives the general pass's rows bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from support.mock_components import clock, gain, integrator

from cosim.engine.recorder import Recorder
from cosim.engine.stepping.general import GeneralPass
from cosim.engine.stepping.ports import wire
from cosim.engine.stepping.retries import RetryingPass
from cosim.engine.stepping.single_rate import HoistedPass, hoisted_applies
from cosim.engine.stepping.state import RunState, SteppingPass
from cosim.errors import ComponentError
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec

STEPS = 10


def run_state(coupling="gauss-seidel", multiples=None, fail_at=None) -> RunState:
    """clock -> a (feedthrough) -> plant (no feedthrough) -> back to nothing; wired and settled by hand."""
    parts = [clock(), gain("a", fail_at=fail_at), integrator("plant")]
    multiples = multiples or {}
    specs = tuple(ComponentSpec(c.name, "mock", {}, multiples.get(c.name, 1)) for c in parts)
    system = SystemSpec(specs, (ConnectionSpec("clock.y", "a.u"), ConnectionSpec("a.y", "plant.u")),
                        Experiment(0.0, 1.0, 0.1, coupling, None))
    components = {c.name: c for c in parts}
    for component in parts:
        component.instantiate()
        component.setup(0.0, 1.0)
        component.exit_initialization()
    ports = wire(system, components)
    columns = [f"{name}.{output}" for name, port in ports.items() for output in port.outputs]
    state = RunState(ports, ["clock", "a", "plant"], coupling, 0.0, 1.0, 0.1, STEPS, Recorder(columns, STEPS + 1), [],
                     published={name: port.read() for name, port in ports.items()})
    state.record()
    return state


def rows(state: RunState) -> np.ndarray:
    return state.recorder.table[:state.recorder.filled].copy()


def advanced(state: RunState, stepper: SteppingPass, counts=(3, 1, 6)) -> RunState:
    for count in counts:
        stepper.advance(state, count)
    return state


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_general_pass_keeps_its_contract(coupling):
    state = advanced(run_state(coupling), GeneralPass())
    assert state.index == STEPS and state.recorder.filled == STEPS + 1
    assert list(rows(state)[:, 0]) == [state.time_at(n) for n in range(STEPS + 1)]
    assert all(port.last_end == STEPS for port in state.ports.values())
    assert state.pending == {}
    table = rows(state)
    delay = 0 if coupling == "gauss-seidel" else 1  # Jacobi: one step per connection
    assert np.array_equal(table[1 + delay:, 2], table[1:STEPS + 1 - delay, 1])  # a.y follows clock.y


@pytest.mark.parametrize("make", [lambda state: HoistedPass(state), lambda state: RetryingPass(2)], ids=["hoisted", "retrying"])
def test_every_python_pass_gives_the_general_pass_rows(make):
    expected = advanced(run_state(), GeneralPass())
    state = run_state()
    assert hoisted_applies(state)
    got = advanced(state, make(state))
    assert np.array_equal(rows(got), rows(expected)) and got.published == expected.published and got.index == expected.index
    assert [p.last_end for p in got.ports.values()] == [p.last_end for p in expected.ports.values()]


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_multi_rate_outputs_wait_in_pending_until_their_step_ends(coupling):
    state = run_state(coupling, multiples={"plant": 4})
    GeneralPass().advance(state, 1)
    assert "plant" in state.pending and state.pending["plant"][0] == 4
    GeneralPass().advance(state, 3)
    assert "plant" not in state.pending and state.ports["plant"].last_end == 4


def test_a_failure_leaves_the_state_at_the_last_complete_point():
    state = run_state(fail_at=0.45)
    with pytest.raises(ComponentError):
        GeneralPass().advance(state, STEPS)
    assert state.index == 5 and state.recorder.filled == 6  # rows 0..5, t = 0.5 s not completed
    assert state.recorder.last_row()[0] == state.time_at(5)
