"""Beyond fixed-step explicit coupling, on the two-mass oscillator split into two C FMUs
(tests/support/c_test_fmus.py) against its monolithic solution, and on the hopper:

- the iterative coupling solves an algebraic loop, at least 10 times more accurately than
  Jacobi at the same step;
- the error estimate is within a factor of 2 of the true error at three steps;
- step control reaches the finest fixed step's largest error with at most a third of its
  macro steps;
- none of them changes a run that does not ask for it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from support.c_test_fmus import OSCILLATOR, build_mixer_fmu

from cosim.engine.coupling.iterative import LoopSettings
from cosim.engine.coupling.step_control import StepControl
from cosim.engine.master import Master
from cosim.errors import SystemDescriptionError
from cosim.hopper.systems import prepare_system
from cosim.system.spec import load_system


@pytest.fixture(scope="module")
def oscillator(oscillator_fmus):
    return oscillator_fmus


def system_file(tmp_path, fmus, mass="Mass", loop=False, coupling="gauss-seidel", step=0.01, start=None):
    start = start or {}
    lines = [f'[experiment]\nstop = 10.0\nstep = {step}\ncoupling = "{coupling}"\n',
             f'[[components]]\nname = "a"\nfmu = "{fmus[mass]}"\nstart = {{ {", ".join(f"{k} = {v}" for k, v in start.get("a", {}).items())} }}\n',
             f'[[components]]\nname = "b"\nfmu = "{fmus["Coupler"]}"\nstart = {{ {", ".join(f"{k} = {v}" for k, v in start.get("b", {}).items())} }}\n']
    for source, target in [("a.x1", "b.x1"), ("a.v1", "b.v1"), ("b.F", "a.F")] + ([("a.a1", "b.a1")] if loop else []):
        lines.append(f'[[connections]]\nfrom = "{source}"\nto = "{target}"\n')
    path = tmp_path / f"oscillator-{mass}-{loop}-{coupling}.toml"
    path.write_text("\n".join(lines))
    return load_system(path)


def monolithic(times, mc=0.0, d1=OSCILLATOR["d1"], d2=OSCILLATOR["d2"]):
    """x1 of the two-mass oscillator, exactly (written from the equations, not from the FMUs)."""
    p = OSCILLATOR
    m1, m2, k1, k2, kc, dc = p["m1"] + mc, p["m2"], p["k1"], p["k2"], p["kc"], p["dc"]
    a = np.array([[0, 1, 0, 0], [-(k1 + kc) / m1, -(d1 + dc) / m1, kc / m1, dc / m1],
                  [0, 0, 0, 1], [kc / m2, dc / m2, -(k2 + kc) / m2, -(d2 + dc) / m2]])
    x0 = np.array([p["x10"], p["v10"], p["x20"], p["v20"]])
    return np.array([(expm(a * t) @ x0)[0] for t in times])


@pytest.mark.parametrize("step", [0.01, 0.005, 0.0025])
def test_the_iterative_coupling_solves_the_algebraic_loop_ten_times_better_than_jacobi(tmp_path, oscillator, step):
    loop = system_file(tmp_path, oscillator, "MassAcc", loop=True, step=step, start={"b": {"mc": 0.8}})
    with pytest.raises(SystemDescriptionError, match="algebraic loop: a, b"):
        Master(loop)  # Gauss-Seidel has no order for it
    errors, iterations = {}, {}
    for coupling in ("jacobi", "iterative"):
        result = Master(loop.with_experiment(coupling=coupling)).run()
        errors[coupling] = np.max(np.abs(result["a.x1"] - monolithic(result.time, mc=0.8)))
        iterations[coupling] = result.metadata.get("iterations")
    assert errors["iterative"] * 10 <= errors["jacobi"], errors
    assert len(iterations["iterative"]) == round(10.0 / step) and max(iterations["iterative"]) <= 5
    assert iterations["jacobi"] is None


def test_aitken_relaxation_needs_far_fewer_iterations_than_the_plain_fixed_point(tmp_path, oscillator):
    loop = system_file(tmp_path, oscillator, "MassAcc", loop=True, coupling="iterative", start={"b": {"mc": 0.8}})
    loop = loop.with_experiment(stop=0.5)
    counts = {}
    for relaxation in ("aitken", "none"):
        master = Master(loop)
        master.initialize()
        master.algorithm.settings = LoopSettings(1e-10, 500, relaxation)
        counts[relaxation] = np.mean(master.run().metadata["iterations"])
    assert counts["aitken"] <= 4 and counts["none"] >= 20, counts


def test_a_loop_member_that_cannot_roll_back_is_refused(tmp_path):
    mixer = build_mixer_fmu(tmp_path)
    path = tmp_path / "mixers.toml"
    path.write_text(f'[experiment]\nstop = 1.0\nstep = 0.1\ncoupling = "iterative"\n\n[[components]]\nname = "p"\nfmu = "{mixer}"\n\n'
                    f'[[components]]\nname = "q"\nfmu = "{mixer}"\n\n[[connections]]\nfrom = "p.y"\nto = "q.u"\n\n'
                    '[[connections]]\nfrom = "q.y"\nto = "p.u"\n')
    with pytest.raises(SystemDescriptionError, match=r"p \(in the loop p, q\) cannot save and restore its state"):
        Master(load_system(path))


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_without_a_loop_the_iterative_coupling_is_gauss_seidel_bit_for_bit(built_fmus, monkeypatch, scenario):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    expected = Master(prepare_system(scenario)).run()
    master = Master(prepare_system(scenario, coupling="iterative"))
    result = master.run()
    assert master.loops == [] and set(result.metadata["iterations"]) == {1}
    for name in expected.columns:
        np.testing.assert_array_equal(result[name], expected[name], err_msg=name)


def rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize("step", [0.01, 0.005, 0.0025])
def test_the_error_estimate_is_within_a_factor_of_two_of_the_true_error_on_the_oscillator(tmp_path, oscillator, step):
    system = system_file(tmp_path, oscillator, step=step)
    estimated = Master(system, error_estimate=True).run()
    plain = Master(system).run()
    np.testing.assert_array_equal(estimated["a.x1"], plain["a.x1"])  # the run itself is the plain run
    reference = Master(system.with_experiment(step=step / 64)).run()
    true = estimated["a.x1"] - reference["a.x1"][::64]
    for measure in (rms, lambda v: float(np.max(np.abs(v)))):
        assert 0.5 <= measure(estimated["a.x1:error"]) / measure(true) <= 2.0


@pytest.fixture(scope="module")
def soft_reference(built_fmus):
    """The soft run at 5e-4 / 64 s: h / 64 for the finest step below, finer for the others."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
        system = prepare_system("soft", step_size=5e-4 / 64)
        return system.experiment.stop, Master(system).run()


@pytest.mark.parametrize("step", [2e-3, 1e-3, 5e-4])
def test_the_error_estimate_is_within_a_factor_of_two_on_the_hoppers_soft_run(built_fmus, monkeypatch, soft_reference, step):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    stop, reference = soft_reference
    master = Master(prepare_system("soft", step_size=step, stop_time=stop), error_estimate=True)
    estimated = master.run()
    assert "the error estimate" in master.stepping_reason
    true = estimated["plant.body_height"] - np.interp(estimated.time, reference.time, reference["plant.body_height"])
    for measure in (rms, lambda v: float(np.max(np.abs(v)))):
        assert 0.5 <= measure(estimated["plant.body_height:error"]) / measure(true) <= 2.0


def test_step_control_reaches_the_finest_steps_error_with_a_third_of_its_macro_steps(tmp_path, oscillator):
    # Released from a displacement and settling (damping 3 N.s/m on each mass): the steps can
    # grow as the motion dies out.
    damped = {"a": {"d1": 3.0}, "b": {"d2": 3.0}}
    system = system_file(tmp_path, oscillator, step=1e-3, start=damped)
    fine = Master(system).run()
    finest = np.max(np.abs(fine["a.x1"] - monolithic(fine.time, d1=3.0, d2=3.0)))
    master = Master(system, step_control=StepControl(3e-3, 64))
    controlled = master.run()
    error = np.max(np.abs(controlled["a.x1"] - monolithic(controlled.time, d1=3.0, d2=3.0)))
    macro = len(controlled.metadata["macro_multiples"])
    assert error <= finest and macro * 3 <= len(fine.time) - 1, (error, finest, macro)
    rejected = controlled.metadata["rejected_steps"]
    assert rejected and all(r["error"] > 3e-3 * 0.999 and "times the tolerance" in r["why"] for r in rejected)
    assert master.stepping == "python" and "step control" in master.stepping_reason


def test_under_step_control_a_fixed_rate_component_keeps_its_rate(tmp_path, oscillator):
    system = system_file(tmp_path, oscillator, "MassFixed", step=1e-3, start={"a": {"d1": 3.0}, "b": {"d2": 3.0}})
    master = Master(system.with_experiment(stop=2.0), step_control=StepControl(3e-3, 64))
    result = master.run()
    assert master.varying == ["b"]
    assert max(result.metadata["macro_multiples"]) > 1
    assert np.all(np.diff(result["a.x1"]) != 0)  # the fixed-rate mass stepped at every base step
