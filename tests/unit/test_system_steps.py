"""A step-size study of a system that is not our hopper finds the order its coupling has.

The two-mass oscillator split into two C FMUs (tests/support/c_test_fmus.py), exported as an
SSP, has a known order under each coupling. Gauss-Seidel and Jacobi hold the coupling force
over each step (a zero-order hold), so their global error is first order. The iterative coupling
on the oscillator's algebraic loop (the coupler's force depends directly on the mass's
acceleration) ramps the inputs linearly over the step and iterates to the end-of-step values,
which makes it second order. The study has no reference but the system at a finer step, and
it must find 1, 1 and 2. The exact solution checks its errors too.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from support.c_test_fmus import OSCILLATOR

from cosim.errors import SystemDescriptionError
from cosim.studies.executors import LocalExecutor, bundle_fmus
from cosim.studies.system_runs import SystemTask, check_outputs, real_outputs, run_system_task, shippable
from cosim.studies.system_steps import system_step_study, write_system_steps
from cosim.system.spec import load_system
from cosim.system.ssp import export_ssp, load_ssp

STEPS = [5e-3, 2.5e-3, 1.25e-3]
STOP = 1.0


@pytest.fixture(scope="module")
def oscillator_ssps(tmp_path_factory, oscillator_fmus):
    """SSPs of the oscillator: (mass FMU, loop, coupling) -> path."""
    folder = tmp_path_factory.mktemp("oscillator-ssp")
    fmus = oscillator_fmus
    ssps = {}
    for mass, loop, coupling, start in (("Mass", False, "gauss-seidel", ""), ("Mass", False, "jacobi", ""),
                                        ("MassAcc", True, "iterative", "start = { mc = 0.8 }\n")):
        text = (f'[experiment]\nstop = {STOP}\nstep = 0.01\ncoupling = "{coupling}"\n\n[[components]]\nname = "a"\n'
                f'fmu = "{fmus[mass]}"\n\n[[components]]\nname = "b"\nfmu = "{fmus["Coupler"]}"\n{start}')
        for source, target in [("a.x1", "b.x1"), ("a.v1", "b.v1"), ("b.F", "a.F")] + ([("a.a1", "b.a1")] if loop else []):
            text += f'\n[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
        toml = folder / f"oscillator-{coupling}.toml"
        toml.write_text(text)
        ssps[coupling] = export_ssp(load_system(toml), folder / f"oscillator-{coupling}.ssp")
    return ssps


def exact_x1(times, mc=0.0):
    """The oscillator's x1, exactly: the matrix exponential of its four states (from the equations, not the FMUs)."""
    p = OSCILLATOR
    m1, m2, k1, k2, kc, dc, d1, d2 = p["m1"] + mc, p["m2"], p["k1"], p["k2"], p["kc"], p["dc"], p["d1"], p["d2"]
    a = np.array([[0, 1, 0, 0], [-(k1 + kc) / m1, -(d1 + dc) / m1, kc / m1, dc / m1],
                  [0, 0, 0, 1], [kc / m2, dc / m2, -(k2 + kc) / m2, -(d2 + dc) / m2]])
    x0 = np.array([p["x10"], p["v10"], p["x20"], p["v20"]])
    return np.array([(expm(a * t) @ x0)[0] for t in times])


def _study(ssp, outputs=("a.x1", "b.x2")):
    system = load_ssp(ssp)
    shipped, files = shippable(system)
    with LocalExecutor(bundle_fmus([], files), processes=1) as executor:
        study = system_step_study(system, STEPS, executor, list(outputs))
    # The files live in the SSP's extraction, as long as the system does: read them while it is here.
    return study, shipped, {name: path.read_bytes() for name, path in files.items()}


@pytest.mark.parametrize(("coupling", "order"), [("gauss-seidel", 1.0), ("jacobi", 1.0), ("iterative", 2.0)])
def test_the_study_finds_the_order_of_each_coupling(oscillator_ssps, coupling, order, tmp_path):
    study, _, _ = _study(oscillator_ssps[coupling])
    assert study["reference_step"] == STEPS[-1] / 16 and study["reference_error"] is None
    for name in ("a.x1", "b.x2"):
        found = study["orders"][name]
        assert found["caveat"] is None
        # The finer-step reference lifts a first-order slope by about 0.035 (system_steps' docstring).
        assert abs(found["order_max"] - order) < 0.15 and abs(found["order_rms"] - order) < 0.15, (name, found)
    files = write_system_steps(study, tmp_path)
    assert [f.name for f in files] == ["sensitivity.csv", "orders.csv", "sensitivity.png"]
    assert (tmp_path / "orders.csv").read_text().splitlines()[1].startswith("a.x1,")


def test_the_errors_against_the_finer_run_are_the_errors_against_the_exact_solution(oscillator_ssps, tmp_path):
    study, shipped, files = _study(oscillator_ssps["jacobi"], ("a.x1",))
    folder = tmp_path / "bundle"
    folder.mkdir()
    for name, data in files.items():
        (folder / name).write_bytes(data)
    for row in study["rows"]:
        run = run_system_task(SystemTask(shipped, row["step_size"], (), ("a.x1",)), folder)
        true = np.abs(run.values["a.x1"][1:] - exact_x1(run.time[1:])).max()
        # Against the exact solution the error is larger by the reference's own, a sixteenth of the finest step's.
        assert row["a.x1:max_error"] == pytest.approx(true, rel=0.1), row


def test_outputs_the_system_lacks_are_named_with_the_nearest(oscillator_ssps):
    available = real_outputs(load_ssp(oscillator_ssps["jacobi"]))
    assert available == ["a.x1", "a.v1", "b.x2", "b.v2", "b.F"]
    with pytest.raises(SystemDescriptionError) as raised:
        check_outputs(["a.x", "plant.body_height", "b.F"], available)
    assert raised.value.problems[:2] == ["--outputs a.x: the system has no Real output of that name (did you mean 'a.x1'?)",
                                         "--outputs plant.body_height: the system has no Real output of that name"]
    assert raised.value.problems[2] == "its Real outputs: a.x1, a.v1, b.x2, b.v2, b.F"


def test_one_step_is_not_a_study(oscillator_ssps):
    with pytest.raises(SystemDescriptionError, match="at least two steps"):
        system_step_study(load_ssp(oscillator_ssps["jacobi"]), [1e-3], None, ["a.x1"])
