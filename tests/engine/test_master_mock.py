"""The master on mock components: time grid, coupling delays, multi-rate, checks, freeing."""

import numpy as np
import pytest
from support.mock_components import MockComponent, clock, gain, integrator

from cosim.engine.master import Master
from cosim.errors import ConnectionCheckError, StepFailedError, SystemDescriptionError
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec


def system(components, connections, stop=1.0, step=0.1, coupling="gauss-seidel", multiples=None, order=None):
    multiples = multiples or {}
    specs = tuple(ComponentSpec(c.name, "mock", {}, multiples.get(c.name, 1)) for c in components)
    links = tuple(ConnectionSpec(a, b) for a, b in connections)
    return SystemSpec(specs, links, Experiment(0.0, stop, step, coupling, order)), {c.name: c for c in components}


def test_time_grid_is_an_integer_clock_ending_on_the_stop_time():
    spec, parts = system([clock()], [], stop=1.0, step=0.1)
    result = Master(spec, parts).run()
    assert len(result.time) == 11
    assert list(result.time) == [n * 0.1 for n in range(10)] + [1.0]
    assert result.time[10] == 1.0 and sum([0.1] * 10) != 1.0  # a float sum would miss it
    spec, parts = system([clock()], [], stop=0.35, step=0.1)
    result = Master(spec, parts).run()
    assert list(result.time) == [0.0, 0.1, 0.2, 0.30000000000000004, 0.35]
    assert parts["clock"].steps[-1][1] == pytest.approx(0.05)  # the last step is shortened


def chain(coupling):
    return system([clock(), gain("a"), gain("b")], [("clock.y", "a.u"), ("a.y", "b.u")], coupling=coupling)


def test_gauss_seidel_chain_has_no_delay():
    spec, parts = chain("gauss-seidel")
    master = Master(spec, parts)
    assert master.order == ["clock", "a", "b"]
    result = master.run()
    assert np.array_equal(result["a.y"], result.time)
    assert np.array_equal(result["b.y"], result.time)


def test_jacobi_adds_one_step_of_delay_per_connection():
    spec, parts = chain("jacobi")
    result = Master(spec, parts).run()
    t = result.time
    assert np.array_equal(result["clock.y"], t)
    assert np.allclose(result["a.y"][1:], t[:-1], atol=0)
    assert np.allclose(result["b.y"][2:], t[:-2], atol=0)


def test_order_is_derived_from_direct_feedthrough_and_loops_are_refused():
    # Declared backwards: b after a after clock.
    spec, parts = system([gain("b"), gain("a"), clock()], [("clock.y", "a.u"), ("a.y", "b.u")])
    assert Master(spec, parts).order == ["clock", "a", "b"]
    spec, parts = system([gain("a"), gain("b")], [("a.y", "b.u"), ("b.y", "a.u")])
    with pytest.raises(SystemDescriptionError, match="algebraic loop"):
        Master(spec, parts)
    spec, parts = system([gain("a"), gain("b")], [("a.y", "b.u"), ("b.y", "a.u")], order=("a", "b"))
    assert Master(spec, parts).order == ["a", "b"]


def test_plant_controller_loop_is_zero_delay_in_gauss_seidel():
    # A plant-like unit (no feedthrough) with a feedthrough controller closing the loop.
    plant = integrator("plant")
    control = gain("control")
    spec, parts = system([control, plant], [("plant.y", "control.u"), ("control.y", "plant.u")])
    master = Master(spec, parts)
    assert master.order == ["plant", "control"]
    master.run()
    # The plant's step from t takes the controller's output at t, which is the plant's state at t.
    for time, _, inputs in plant.steps:
        assert inputs["u"] == pytest.approx(time, abs=1e-15)


def test_multi_rate_outputs_appear_at_the_end_of_the_components_own_step():
    spec, parts = system([clock("slow"), clock("fast")], [], stop=1.0, step=0.1, multiples={"slow": 3})
    result = Master(spec, parts).run()
    slow = result["slow.y"]
    # slow steps at 0, 0.3, 0.6, 0.9 (the last one shortened to 1.0); its value is published at its step end.
    expected = [0.0, 0.0, 0.0, 0.3, 0.3, 0.3, 0.6, 0.6, 0.6, 0.9, 1.0]
    assert slow == pytest.approx(expected, abs=1e-12)
    assert [s[0] for s in parts["slow"].steps] == pytest.approx([0.0, 0.3, 0.6, 0.9])
    assert [s[1] for s in parts["slow"].steps] == pytest.approx([0.3, 0.3, 0.3, 0.1])
    assert np.array_equal(result["fast.y"], result.time)


def test_slow_feedthrough_controller_samples_at_its_step_end():
    plant = integrator("plant")
    control = gain("control")
    spec, parts = system([plant, control], [("plant.y", "control.u"), ("control.y", "plant.u")],
                         multiples={"control": 4}, stop=1.2)
    master = Master(spec, parts)
    master.run()
    # The controller steps over [0, 0.4], [0.4, 0.8] ... and reads the plant at the step end:
    # a zero-delay sampled controller of period 0.4; the plant holds that value for 0.4 s.
    for time, _, inputs in plant.steps:
        assert inputs["u"] == pytest.approx(0.4 * np.floor(time / 0.4 + 1e-9), abs=1e-12)


def test_component_failure_frees_every_instance_and_keeps_the_good_samples():
    spec, parts = system([clock(), gain("a", fail_at=0.5), gain("b")], [("clock.y", "a.u"), ("a.y", "b.u")])
    master = Master(spec, parts)
    with pytest.raises(StepFailedError) as failure:
        master.run()
    error = failure.value
    assert error.instance == "a" and error.time == pytest.approx(0.5) and error.status == 3
    assert "mock failure" in str(error)
    assert all(part.freed for part in parts.values())
    assert not error.result.complete
    assert error.result.time[-1] == pytest.approx(0.5)  # the last good communication point


def test_every_connection_problem_is_reported_at_once():
    a = MockComponent("a", inputs=["u"], outputs={"y": lambda t, u: 0.0, "n": lambda t, u: 0}, units={"y": "N", "u": "m"},
                      types={"n": "Integer"})
    b = MockComponent("b", inputs=["u", "v", "w", "x"], outputs={"y": lambda t, u: 0.0}, units={"u": "N.m"})
    connections = [
        ("a.y", "b.u"),  # unit N into N.m
        ("a.yy", "b.v"),  # unknown variable
        ("c.y", "b.w"),  # unknown instance
        ("a.u", "b.x"),  # an input as a source
        ("a.n", "a.u"),  # Integer into Real
        ("b.y", "b.u"),  # a second source for b.u
    ]
    spec, parts = system([a, b], connections)
    with pytest.raises(ConnectionCheckError) as error:
        Master(spec, parts)
    problems = error.value.problems
    assert len(problems) == 6
    text = "\n".join(problems)
    for fragment in ("unit N does not match N.m", "no variable 'yy' (did you mean 'y'?)", "unknown instance 'c'",
                     "a.u is an input", "type Integer does not match Real", "already has a source"):
        assert fragment in text


def test_scaled_connection_converts_units():
    a = MockComponent("a", outputs={"y": lambda t, u: 2.0}, units={"y": "N.m"})
    b = MockComponent("b", inputs=["u"], outputs={"y": lambda t, u: u["u"]}, feedthrough=True, units={"u": "N.mm"})
    specs = (ComponentSpec("a", "mock"), ComponentSpec("b", "mock"))
    spec = SystemSpec(specs, (ConnectionSpec("a.y", "b.u", factor=1000.0, offset=1.0),), Experiment(0.0, 0.3, 0.1))
    result = Master(spec, {"a": a, "b": b}).run()
    assert result["b.y"][-1] == 2001.0


def test_step_wise_api():
    spec, parts = chain("gauss-seidel")
    master = Master(spec, parts)
    master.initialize()
    assert master.time == 0.0
    master.step()
    assert master.time == pytest.approx(0.1)
    assert master.get("b.y") == pytest.approx(0.1)
    master.set("b.gain", 3.0)
    assert master.run_until(0.5) == pytest.approx(0.5)
    assert master.get("b.y") == pytest.approx(1.5)
    with pytest.raises(SystemDescriptionError, match="did you mean 'y'"):
        master.get("b.yy")
    master.close()
    assert all(part.freed for part in parts.values())


def test_unconnected_inputs_are_warned_about():
    spec, parts = system([gain("a")], [])
    master = Master(spec, parts)
    assert any("a.u is not connected" in w for w in master.warnings)


def test_non_finite_output_stops_the_run_naming_the_variable():
    bad = MockComponent("bad", outputs={"y": lambda t, u: float("nan") if t > 0.25 else t})
    spec, parts = system([bad, clock()], [])
    with pytest.raises(StepFailedError) as failure:
        Master(spec, parts).run()
    assert failure.value.instance == "bad" and "y = nan" in str(failure.value)
    assert failure.value.result.time[-1] == pytest.approx(0.2)
    assert all(p.freed for p in parts.values())


def test_warnings_are_recorded_or_stop_the_run_when_asked():
    spec, parts = system([MockComponent("w", outputs={"y": lambda t, u: t}, status_at={0.3: 1})], [])
    result = Master(spec, parts).run()
    assert result.complete and any("fmi2Warning" in w for w in result.metadata["warnings"])
    spec, parts = system([MockComponent("w", outputs={"y": lambda t, u: t}, status_at={0.3: 1})], [])
    with pytest.raises(StepFailedError, match="stop_on_warning"):
        Master(spec, parts, stop_on_warning=True).run()


def test_a_hanging_component_is_stopped_by_the_per_step_limit():
    import time

    spec, parts = system([MockComponent("slow", outputs={"y": lambda t, u: t}, sleep_at=0.2), clock()], [])
    started = time.monotonic()
    with pytest.raises(StepFailedError, match="per-step limit of 0.2 s") as failure:
        Master(spec, parts, step_timeout=0.2).run()
    assert time.monotonic() - started < 5
    assert failure.value.instance == "slow" and failure.value.result.time[-1] == pytest.approx(0.2)
    assert all(p.freed for p in parts.values())


def test_discard_is_retried_with_smaller_steps_when_asked():
    picky = MockComponent("picky", inputs=["u"], outputs={"y": lambda t, u: t}, max_step=0.03)
    spec, parts = system([clock(), picky], [("clock.y", "picky.u")], stop=0.2, step=0.1)
    with pytest.raises(StepFailedError) as failure:
        Master(spec, parts).run()
    assert failure.value.status == 2
    picky = MockComponent("picky", inputs=["u"], outputs={"y": lambda t, u: t}, max_step=0.03)
    spec, parts = system([clock(), picky], [("clock.y", "picky.u")], stop=0.2, step=0.1)
    master = Master(spec, parts, discard_retries=2)
    result = master.run()
    assert result.complete and list(result.time) == [0.0, 0.1, 0.2]
    assert [round(s[1], 12) for s in picky.steps] == [0.025] * 8  # 0.1 s as 4 sub-steps, twice
    assert result["picky.y"][-1] == pytest.approx(0.2)
    assert any("4 sub-steps" in w for w in result.metadata["warnings"])


def loop(coupling, picky_step=None, stop=0.4, step=0.1):
    """An integrator fed back through a gain: with Jacobi each connection is one step late, so
    the values depend on where the steps fall. ``picky_step``: the integrator discards longer steps."""
    acc = integrator("acc", max_step=picky_step)
    return system([acc, gain("k")], [("acc.y", "k.u"), ("k.y", "acc.u")], stop=stop, step=step, coupling=coupling)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_retried_sub_steps_are_the_run_at_the_sub_step(coupling):
    """A step retried as 2 sub-steps after a Discard is two steps of half the size, in the same
    coupling: the retried run equals a run at h/2 at every sample the two share."""
    spec, parts = loop(coupling, picky_step=0.05)
    retried = Master(spec, parts, discard_retries=1).run()
    spec, parts = loop(coupling, step=0.05)
    fine = Master(spec, parts).run()
    assert retried.complete and len(retried.time) == 5
    for name in ("acc.y", "k.y"):
        assert np.array_equal(retried[name], fine[name][::2]), name
    assert sum("2 sub-steps" in w for w in retried.metadata["warnings"]) == 4


def test_time_grid_length_counts_steps_from_any_start():
    from cosim.engine.master import time_grid_length

    assert time_grid_length(1.0, 2.0, 0.1) == 10
    assert time_grid_length(0.0, 1e-3, 1.0) == 1  # a step longer than the run: one short step
    assert time_grid_length(0.0, 1.0 + 1.5e-9, 1.0) == 2  # a remainder above the 1e-9 tolerance is a step
    assert time_grid_length(0.0, 1.0 + 0.5e-9, 1.0) == 1  # below it, round-off


def test_a_long_run_grows_the_result_table_and_keeps_every_row():
    # 10,000 steps: the recorder starts with room for 4,096 rows and grows as it goes.
    spec, parts = system([clock()], [], stop=1.0, step=1e-4)
    result = Master(spec, parts).run()
    assert len(result.time) == 10_001 and result.time[-1] == 1.0
    assert np.array_equal(result["clock.y"][:-1], np.arange(10_000) * 1e-4)
    assert result["clock.y"][-1] == 1.0


def test_a_warning_is_recorded_and_stops_with_its_time_and_the_fmus_message():
    spec, parts = system([MockComponent("w", outputs={"y": lambda t, u: t}, status_at={0.3: 1})], [], stop=0.5)
    result = Master(spec, parts).run()
    assert result.metadata["warnings"][:2] == ["w: doStep returned fmi2Warning at t = 0.30000000000000004 s",
                                                "w: doStep returned fmi2Warning at t = 0.4 s"]
    spec, parts = system([MockComponent("w", outputs={"y": lambda t, u: t}, status_at={0.3: 1})], [], stop=0.5)
    with pytest.raises(StepFailedError) as failure:
        Master(spec, parts, stop_on_warning=True).run()
    error = failure.value
    assert (error.instance, error.call, error.time, error.status) == ("w", "doStep", 0.30000000000000004, 1)
    assert "returned fmi2Warning (stop_on_warning)" in str(error)
