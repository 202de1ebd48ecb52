"""The compiled Gauss-Seidel pass gives what the Python pass gives: same samples bit for bit,
same calls in the same order, same warnings, same failures with the same partial results."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.native_mocks import CallbackComponent, without_repeated_sets

from cosim.engine.master import Master
from cosim.engine.stepping import native
from cosim.errors import StepFailedError
from cosim.hopper.systems import prepare_system
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec

pytestmark = pytest.mark.skipif(native.load() is None, reason=f"compiled pass unavailable: {native.unavailable_reason()}")


def identical(a, b) -> bool:
    return (np.array_equal(a.time, b.time) and a.columns.keys() == b.columns.keys()
            and all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns))


def hopper_like(**options):
    """A plant (no feedthrough, Real, Integer and Boolean outputs) and a feedthrough controller
    wired through a scaled connection, with a loop back: the shape of the hopper systems."""
    plant = CallbackComponent(
        "plant", inputs=["torque"],
        outputs={"x": lambda t, u: math.sin(7.0 * t) + 0.1 * u["torque"], "hops": lambda t, u: int(3 * t),
                 "contact": lambda t, u: math.sin(7.0 * t) > 0.0},
        types={"hops": "Integer", "contact": "Boolean"}, **options.get("plant", {}))
    controller = CallbackComponent(
        "controller", inputs=["x_mm", "contact"],
        outputs={"torque": lambda t, u: -0.002 * u["x_mm"] + (0.5 if u["contact"] else 0.0), "mode": lambda t, u: int(u["contact"])},
        types={"contact": "Boolean", "mode": "Integer"}, feedthrough=True, **options.get("controller", {}))
    connections = (ConnectionSpec("plant.x", "controller.x_mm", factor=1000.0, offset=0.25),
                   ConnectionSpec("plant.contact", "controller.contact"),
                   ConnectionSpec("controller.torque", "plant.torque"))
    spec = SystemSpec((ComponentSpec("controller", "mock"), ComponentSpec("plant", "mock")), connections,
                      Experiment(0.0, 1.0, 0.013, options.get("coupling", "gauss-seidel")))
    # The last step is shortened; the controller is declared first (Jacobi steps it first).
    return spec, {"plant": plant, "controller": controller}


COUPLINGS = pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])


def both(make, progress=False, **master_options):
    """Run the same system with the compiled pass and with the Python pass."""
    outcomes = []
    for compiled in (True, False):
        spec, parts = make()
        master = Master(spec, parts, compiled=compiled, **master_options)
        fractions = []
        try:
            result, error = master.run(progress=fractions.append if progress else None), None
        except StepFailedError as failure:
            result, error = failure.result, failure
        assert master.stepping == ("compiled" if compiled else "python")
        outcomes.append((master, parts, result, error, fractions))
    return outcomes


@COUPLINGS
def test_the_hopper_like_system_is_stepped_compiled_and_matches_bit_for_bit(coupling):
    (fast, fast_parts, fast_result, _, _), (slow, slow_parts, slow_result, _, _) = both(lambda: hopper_like(coupling=coupling))
    assert fast.stepping == "compiled" and slow.stepping == "python"
    assert fast_result.metadata["stepping"] == "compiled"
    assert identical(fast_result, slow_result) and fast_result.complete and len(fast_result.time) == 78
    for name in fast_parts:
        assert fast_parts[name].calls == without_repeated_sets(slow_parts[name].calls)  # same FMI calls, same order
        assert fast_parts[name].steps == slow_parts[name].steps  # same times, step sizes and inputs
    assert fast_result["controller.mode"].max() == 1.0 and fast_result["plant.hops"][-1] == 3.0


@COUPLINGS
def test_warnings_are_recorded_the_same_way_or_stop_the_run(coupling):
    def make():
        return hopper_like(plant={"status_at": {0.3: 1, 0.4: 0}}, controller={"status_at": {0.35: 1, 0.36: 0}},
                           coupling=coupling)
    (fast, _, fast_result, _, _), (slow, _, slow_result, _, _) = both(make)
    assert identical(fast_result, slow_result) and fast_result.complete
    assert fast.warnings == slow.warnings and len(fast.warnings) == 8  # 7 of the plant, 1 of the controller
    outcomes = both(make, stop_on_warning=True)
    (_, _, fast_result, fast_error, _), (_, _, slow_result, slow_error, _) = outcomes
    assert fast_error is not None and str(fast_error) == str(slow_error)
    assert identical(fast_result, slow_result) and not fast_result.complete


@pytest.mark.parametrize("options", [
    {"plant": {"fail_at": 0.5}},  # doStep returns Error
    {"controller": {"get_status_at": {0.5: 2}}},  # a get returns Discard
    {"controller": {"set_status_at": {0.5: 3}}},  # a set returns Error
    {"plant": {"outputs_override": "nan"}},  # a NaN output
], ids=["doStep", "get", "set", "nan"])
@COUPLINGS
def test_failures_give_the_same_error_and_the_same_partial_result(options, coupling):
    def make():
        spec, parts = hopper_like(**{k: {o: v for o, v in opts.items() if o != "outputs_override"} for k, opts in options.items()},
                                  coupling=coupling)
        if options.get("plant", {}).get("outputs_override") == "nan":
            parts["plant"].functions["x"] = lambda t, u: math.nan if t > 0.5 else t
        return spec, parts

    (_, fast_parts, fast_result, fast_error, _), (_, slow_parts, slow_result, slow_error, _) = both(make)
    assert fast_error is not None and slow_error is not None
    assert (fast_error.instance, fast_error.call, fast_error.time, fast_error.status) == \
           (slow_error.instance, slow_error.call, slow_error.time, slow_error.status)
    assert identical(fast_result, slow_result) and not fast_result.complete and 0.45 < fast_result.time[-1] < 0.55
    for name in fast_parts:
        assert fast_parts[name].calls == without_repeated_sets(slow_parts[name].calls)
        assert fast_parts[name].freed and slow_parts[name].freed


def test_progress_comes_in_blocks_and_can_stop_the_run_between_steps():
    def long():
        spec, parts = hopper_like()
        return spec.with_experiment(step=1e-3), parts

    (_, _, fast_result, _, fractions), (_, _, slow_result, _, _) = both(long, progress=True)
    assert identical(fast_result, slow_result)
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and 1 < len(fractions) < 10

    spec, parts = long()
    master = Master(spec, parts)

    def interrupt(fraction):
        if fraction > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        master.run(progress=interrupt)
    partial = master.result()
    assert not partial.complete and len(partial.time) == master.index + 1
    assert np.array_equal(partial["plant.x"], slow_result["plant.x"][:len(partial.time)])


def test_step_by_step_and_mixed_use_matches_one_run():
    spec, parts = hopper_like()
    master = Master(spec, parts)
    master.initialize()
    for _ in range(5):
        master.step()
    master.set("controller.gain", 1.0)
    master.run_until(0.5)
    assert master.get("plant.x") == master.result()["plant.x"][-1]
    master.run_until(1.0)
    master.close()
    (_, _, reference, _, _), _ = both(hopper_like)
    assert identical(master.result(), reference)


def multi_rate(multiples: dict[str, int], **options):
    """The hopper-like system with ``{instance: step_multiple}``."""
    from dataclasses import replace

    spec, parts = hopper_like(**options)
    components = tuple(replace(c, step_multiple=multiples.get(c.name, 1)) for c in spec.components)
    return replace(spec, components=components), parts


# Controller (feedthrough: stepped when its step ends) and plant (stepped at its start) slower
# than the base step, alone or both, with steps that do not divide the run (the last is cut).
MULTIPLES = pytest.mark.parametrize("multiples", [{"controller": 2}, {"plant": 3}, {"controller": 4, "plant": 3}],
                                    ids=["controller-2", "plant-3", "controller-4-plant-3"])


@MULTIPLES
@COUPLINGS
def test_multi_rate_systems_are_stepped_compiled_and_match_bit_for_bit(multiples, coupling):
    (fast, fast_parts, fast_result, _, _), (_, slow_parts, slow_result, _, _) = both(
        lambda: multi_rate(multiples, coupling=coupling))
    assert fast_result.metadata["stepping"] == "compiled" and identical(fast_result, slow_result) and fast_result.complete
    for name in fast_parts:
        assert fast_parts[name].calls == without_repeated_sets(slow_parts[name].calls)
        assert fast_parts[name].steps == slow_parts[name].steps
    # Each component stepped at its own rate (the last step is shortened to the stop time).
    assert len(fast_parts["plant"].steps) == math.ceil(77 / multiples.get("plant", 1))
    assert fast_parts["controller"].steps[0][1] == pytest.approx(0.013 * multiples.get("controller", 1))


@MULTIPLES
@COUPLINGS
def test_multi_rate_warnings_and_failures_match(multiples, coupling):
    def warning():
        return multi_rate(multiples, plant={"status_at": {0.3: 1, 0.4: 0}}, controller={"status_at": {0.35: 1, 0.36: 0}},
                          coupling=coupling)

    (fast, _, fast_result, _, _), (slow, _, slow_result, _, _) = both(warning)
    assert identical(fast_result, slow_result) and fast.warnings == slow.warnings and fast.warnings
    def with_nan():
        spec, parts = multi_rate(multiples, coupling=coupling)
        parts["plant"].functions["x"] = lambda t, u: math.nan if t > 0.5 else t
        return spec, parts

    for options in ({"plant": {"fail_at": 0.5}}, {"controller": {"get_status_at": {0.5: 2}}},
                    {"controller": {"set_status_at": {0.5: 3}}}, "nan"):
        (_, fast_parts, fast_result, fast_error, _), (_, slow_parts, slow_result, slow_error, _) = both(
            with_nan if options == "nan" else lambda options=options: multi_rate(multiples, coupling=coupling, **options))
        if options == "nan":  # the message names the output and its value (the mocks' FMU logs differ by pass)
            assert str(fast_error) == str(slow_error) and "x = nan" in str(fast_error)
        assert (fast_error.instance, fast_error.call, fast_error.time, fast_error.status) == \
               (slow_error.instance, slow_error.call, slow_error.time, slow_error.status), options
        assert identical(fast_result, slow_result) and not fast_result.complete, options
        for name in fast_parts:
            assert fast_parts[name].calls == without_repeated_sets(slow_parts[name].calls), options


def test_where_the_compiled_pass_does_not_apply_the_result_says_why(monkeypatch):
    spec, parts = hopper_like()
    result = Master(spec, parts, step_timeout=5.0).run()
    assert result.metadata["stepping"] == "python: a per-step time limit (only the Python pass can interrupt a doStep)"
    spec, parts = hopper_like()
    assert Master(spec, parts, compiled=False).run().metadata["stepping"] == "python: compiled=False was asked for"
    monkeypatch.setenv(native.DISABLE_VARIABLE, "0")
    spec, parts = hopper_like()
    master = Master(spec, parts)
    master.initialize()
    assert master.stepping == "python" and native.unavailable_reason() == f"{native.DISABLE_VARIABLE}=0"
    assert master.result().metadata["stepping"] == f"python: no compiled pass on this machine ({native.DISABLE_VARIABLE}=0)"
    master.close()


def test_without_a_compiler_the_master_falls_back(monkeypatch, tmp_path):
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setattr("toolchain.compiler.c_compiler", lambda: "/bin/false")
    assert native.load() is None and "compiling gauss_seidel.c failed" in native.unavailable_reason()
    assert not list((tmp_path / "native").glob("*"))  # no half-written library left behind
    spec, parts = hopper_like()
    result = Master(spec, parts).run()
    assert result.metadata["stepping"].startswith("python: no compiled pass on this machine (compiling") and result.complete


def test_a_fresh_cache_compiles_the_library(monkeypatch, tmp_path):
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(tmp_path))
    assert native.load() is not None
    assert [p.suffix for p in (tmp_path / "native").iterdir()] == [".so"]


@pytest.mark.parametrize("scenario", ["undisturbed", "drop", "soft"])
@pytest.mark.parametrize("controller", ["passive", "force", "force-c"])
def test_the_reproduction_runs_match_bit_for_bit(built_fmus, scenario, controller):
    build = next(iter(built_fmus.values())).parent
    system = prepare_system(scenario, controller, step_size=1e-3)
    fast, slow = Master(system, build_dir=build), Master(system, build_dir=build, compiled=False)
    fast_result, slow_result = fast.run(), slow.run()
    assert fast.stepping == "compiled" and identical(fast_result, slow_result)
    assert fast.warnings == slow.warnings


@pytest.mark.parametrize("controller", ["force", "force-c3"])
@COUPLINGS
def test_the_hopper_with_a_slower_controller_matches_bit_for_bit(built_fmus, controller, coupling):
    from dataclasses import replace

    build = next(iter(built_fmus.values())).parent
    system = prepare_system("drop", controller, step_size=5e-4, coupling=coupling)
    system = replace(system, components=tuple(replace(c, step_multiple=2 if c.name == "controller" else 1)
                                              for c in system.components))
    fast, slow = Master(system, build_dir=build), Master(system, build_dir=build, compiled=False)
    fast_result, slow_result = fast.run(), slow.run()
    assert fast.stepping == "compiled" and identical(fast_result, slow_result) and fast.warnings == slow.warnings


def test_an_fmi3_system_is_compiled_too_and_matches(built_fmus):
    build = next(iter(built_fmus.values())).parent
    system = prepare_system("soft", "force-c3", step_size=1e-3)
    fast, slow = Master(system, build_dir=build), Master(system, build_dir=build, compiled=False)
    assert identical(fast.run(), slow.run()) and fast.stepping == "compiled"


def fmi3_like(**options):
    """The hopper-like system with FMI 3 entry points and narrow element types: Float32 and
    Float64 Reals, Int8 and UInt16 integers, C bool Booleans, mixed with an FMI 2 controller."""
    spec, parts = hopper_like(**options)
    plant = parts["plant"]
    plant.version = 3
    plant.elements = {"x": "float32", "hops": "int8", "contact": "bool", "torque": "float32"}
    parts["controller"].elements = {"mode": "int32"}
    return spec, parts


def test_fmi3_calling_conventions_and_element_types_match_the_python_pass():
    (fast, fast_parts, fast_result, _, _), (_, slow_parts, slow_result, _, _) = both(fmi3_like)
    assert identical(fast_result, slow_result) and fast_result.complete
    for name in fast_parts:
        assert fast_parts[name].calls == without_repeated_sets(slow_parts[name].calls)
        assert fast_parts[name].steps == slow_parts[name].steps
    x = fast_result["plant.x"]
    assert np.array_equal(x, x.astype(np.float32).astype(np.float64))  # went through a float32


def test_an_fmi3_request_to_terminate_ends_the_run_cleanly_the_same_way():
    (_, _, fast_result, fast_error, _), (_, _, slow_result, slow_error, _) = both(
        lambda: fmi3_like(plant={"terminate_at": 0.5}))
    assert fast_error is None and slow_error is None  # the standard's normal end, not a failure
    assert identical(fast_result, slow_result) and fast_result.complete
    # The plant asks from its step starting at 0.507 s (the first at or after 0.5 s, h = 13 ms):
    # the run ends at 0.507 s, the last point every component completed.
    assert fast_result.metadata["terminated_by"] == slow_result.metadata["terminated_by"] == {"instance": "plant", "time": 0.507}
    assert fast_result.time[-1] == slow_result.time[-1] == 0.507


@COUPLINGS
def test_a_request_to_terminate_after_finishing_the_step_records_that_step_in_both_passes(coupling):
    # As Reference-FMUs' Stair: the plant finishes the step from 0.507 s, then asks to end. The
    # controller after it (Gauss-Seidel) or beside it (Jacobi) completes that step too, and the
    # run ends with its row at 0.52 s.
    (_, _, fast_result, fast_error, _), (_, _, slow_result, slow_error, _) = both(
        lambda: fmi3_like(plant={"terminate_at": 0.5, "terminate_completed": True}, coupling=coupling))
    assert fast_error is None and slow_error is None
    assert identical(fast_result, slow_result) and fast_result.complete
    assert fast_result.metadata["terminated_by"] == slow_result.metadata["terminated_by"] == {"instance": "plant", "time": 0.52}
    assert fast_result.time[-1] == 0.52 and fast_result.time[-2] == 0.507


def test_64_bit_integers_keep_the_python_pass(built_fmus):
    from cosim.fmi import open_fmu_component

    unit = open_fmu_component("controller", built_fmus["ForceControllerC3"])
    outputs = [name for name, v in unit.variables.items() if v.causality == "output"]
    unit.instantiate()
    try:
        assert unit.native_calls(outputs, []).version == 3
        unit.fmi3_types["mode"] = "Int64"  # doubles carry integers exactly up to 2^53 only
        assert unit.native_calls(outputs, []) is None
    finally:
        unit.free()


@pytest.mark.parametrize("behaviour", [1, 2, 3], ids=["discard", "fatal", "nan"])
def test_a_failing_fmu_reports_the_same_in_both_passes(misbehaving_fmu, behaviour):
    spec = SystemSpec((ComponentSpec("bad", str(misbehaving_fmu), {"behaviour": behaviour, "fail_time": 0.5}),),
                      (), Experiment(0.0, 1.0, 0.1))
    failures = []
    for compiled in (True, False):
        with pytest.raises(StepFailedError) as failure:
            Master(spec, compiled=compiled).run()
        failures.append(failure.value)
    fast, slow = failures
    assert str(fast) == str(slow) and fast.status == slow.status and identical(fast.result, slow.result)


def test_a_value_set_by_hand_is_overwritten_by_its_connection_at_the_next_step():
    """The compiled pass skips a set of unchanged inputs; a Master.set in between makes the next
    set go through, as the Python pass's (the contact flag is unchanged for many steps here)."""
    runs = []
    for compiled in (True, False):
        spec, parts = hopper_like()
        master = Master(spec, parts, compiled=compiled)
        master.initialize()
        master.run_until(0.5)
        held = master.get("controller.contact")
        master.set("controller.contact", not held)
        master.run_until(spec.experiment.stop)
        master.close()
        runs.append(parts["controller"].steps)
    assert runs[0] == runs[1]
