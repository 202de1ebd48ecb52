"""The thesis's six runs through the real FMUs and the master.

Passive runs must reproduce docs/physics.md exactly at any step (the plant is exact and the ground
switches in flight). Force-controlled runs converge to the monolithic reference; the tolerance
is derived from the runs themselves: the coupling error is first order in the step, so the error
at h/2 is about the difference between the runs at h and h/2 (a factor 2 covers an observed
order anywhere in 0.6 to 1.6).
"""

import re
from pathlib import Path

import numpy as np
import pytest
from support.readme_figures import reads_as

from controller import NominalHopper
from cosim.analysis.cases import reference_case
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.reference import simulate_reference
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system

STUDIES = Path(__file__).resolve().parents[2] / "docs" / "studies.md"
NOMINAL = NominalHopper()
T = NOMINAL.period


def cosim(built_fmus, scenario, controller, step, coupling="gauss-seidel", stop=3 * T):
    system = prepare_system(scenario, controller, step_size=step, stop_time=stop, coupling=coupling)
    return Master(system, build_dir=next(iter(built_fmus.values())).parent).run()


@pytest.mark.parametrize("step", [1e-2, 1e-3])
def test_passive_runs_match_model_md_at_any_step(built_fmus, step):
    expected = {
        "undisturbed": ([500.1928] * 3, [NOMINAL.stance_duration] * 3, [0.0, 0.0]),
        "drop": ([500.1928, 607.8, 500.1928], [NOMINAL.stance_duration, 0.1116, NOMINAL.stance_duration], [0.0, 0.06772]),
        "soft": ([500.1928, 390.8, 390.8], [NOMINAL.stance_duration, 0.1711, 0.1711], [0.0, 0.05614]),
    }
    for name, (peaks, stances, lags) in expected.items():
        result = cosim(built_fmus, name, "passive", step)
        metrics = compute_metrics(result, NOMINAL)
        hops = metrics.hops[:3]
        assert [h.peak_force for h in hops] == pytest.approx(peaks, abs=0.05), name
        assert [h.stance_duration for h in hops] == pytest.approx(stances, abs=5e-5), name
        assert [h.apex_lag for h in hops[:2]] == pytest.approx(lags, abs=5e-6), name
        energy = result["plant.mechanical_energy"]
        assert energy.max() - energy.min() < 1e-9, name


def test_passive_event_times_do_not_depend_on_the_step(built_fmus):
    for name in ("drop", "soft"):
        coarse = compute_metrics(cosim(built_fmus, name, "passive", 1e-2), NOMINAL)
        fine = compute_metrics(cosim(built_fmus, name, "passive", 5e-4), NOMINAL)
        assert len(coarse.hops) == len(fine.hops) == 3, name  # zip below would hide a hop missing on one side
        for a, b in zip(coarse.hops, fine.hops):
            assert a.touchdown_time == pytest.approx(b.touchdown_time, abs=1e-9)
            assert a.peak_force == pytest.approx(b.peak_force, abs=1e-9)
            assert a.apex_height == pytest.approx(b.apex_height, abs=1e-9) or np.isnan(a.apex_height)


@pytest.mark.parametrize("scenario", ["undisturbed", "soft"])
def test_force_controlled_cosimulation_converges_to_the_reference(built_fmus, scenario):
    case = reference_case(scenario, "force")
    reference = simulate_reference(case.plant, case.schedule, case.controller, 3 * T)
    coarse = cosim(built_fmus, scenario, "force", 2e-4)
    fine = cosim(built_fmus, scenario, "force", 1e-4)

    def on_fine_grid(result):
        return np.interp(fine.time, result.time, result["plant.body_height"])

    y_reference = np.interp(fine.time, reference.time, reference["plant.body_height"])
    error_fine = np.abs(fine["plant.body_height"] - y_reference).max()
    estimate = np.abs(on_fine_grid(coarse) - fine["plant.body_height"]).max()
    assert error_fine <= 2.0 * estimate + 1e-9, (error_fine, estimate)
    assert error_fine < 1e-3  # and well under a millimetre at h = 0.1 ms


def test_gauss_seidel_is_no_worse_than_jacobi(built_fmus):
    case = reference_case("soft", "force")
    reference = simulate_reference(case.plant, case.schedule, case.controller, 3 * T)
    errors = {}
    for coupling in ("gauss-seidel", "jacobi"):
        result = cosim(built_fmus, "soft", "force", 1e-3, coupling)
        y_reference = np.interp(result.time, reference.time, reference["plant.body_height"])
        errors[coupling] = np.abs(result["plant.body_height"] - y_reference).max()
    assert errors["gauss-seidel"] <= errors["jacobi"], errors
    # docs/studies.md quotes both, as printed there (rounded to its digits).
    quoted = re.search(r"max CoM error ([\d.]+) mm against ([\d.]+) mm on the soft run at 1 ms", STUDIES.read_text())
    assert quoted, "docs/studies.md no longer quotes the Gauss-Seidel and Jacobi errors"
    assert reads_as(quoted.group(1), 1e3 * errors["gauss-seidel"]), (quoted.group(0), errors)
    assert reads_as(quoted.group(2), 1e3 * errors["jacobi"]), (quoted.group(0), errors)


def test_swapping_the_controller_is_one_option(built_fmus, tmp_path):
    # The same controller FMU under another path: one --fmu option, identical numbers.
    import shutil

    copy = tmp_path / "MyController.fmu"
    shutil.copy2(built_fmus["ForceController"], copy)
    build = next(iter(built_fmus.values())).parent
    a = Master(prepare_system("drop", "force", stop_time=0.6), build_dir=build).run()
    b = Master(prepare_system("drop", "force", stop_time=0.6, fmu_overrides=[f"controller={copy}"]), build_dir=build).run()
    assert np.array_equal(a["plant.body_height"], b["plant.body_height"])
