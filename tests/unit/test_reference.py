"""The monolithic reference against the analytic passive hopper, and force = passive undisturbed.

The reference runs Radau at rtol 1e-10, atol 1e-12 with events located by scipy's root finder
on the dense output. The analytic values are computed here in closed form (docs/physics.md sections 2
and 4), not taken from the code under test, and compared at the solver's own accuracy: 1e-7 N on
peak forces (2e-10 of 500 N), 1e-9 s on durations and lags, 1e-9 m on apex heights. docs/physics.md's
rounded figures are checked against the same closed form to the digits it prints.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from controller import ForceControllerParameters, NominalHopper
from cosim.analysis.cases import reference_case
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.reference import ReferenceOptions, simulate_reference
from ground import scenario
from plant import PlantParameters

NOMINAL = NominalHopper()
T = NOMINAL.period
M, G, K, LEG, Y0 = 10.0, 9.81, 1.0e4, 0.15, 0.2275


def _passive_stance(fall_height: float, stiffness: float) -> tuple[float, float, float]:
    """Peak force [N], stance duration [s] and fall time [s] of a passive stance after a fall of
    ``fall_height`` [m] onto a leg of series stiffness ``stiffness`` [N/m] (docs/physics.md section 2)."""
    v = math.sqrt(2.0 * G * fall_height)
    w = math.sqrt(stiffness / M)
    x_static = G / w**2
    amplitude, phase = math.hypot(x_static, v / w), math.atan2(x_static, v / w)
    return stiffness * (x_static + amplitude), (math.pi + 2.0 * phase) / w, math.sqrt(2.0 * fall_height / G)


PEAK, STANCE, FALL = _passive_stance(Y0 - LEG, K)
PERIOD = 2.0 * FALL + STANCE
DROP_PEAK, DROP_STANCE, DROP_FALL = _passive_stance(Y0 - LEG + 0.05, K)
SOFT_PEAK, SOFT_STANCE, _ = _passive_stance(Y0 - LEG, 1.0 / (1.0 / K + 1.0e-4))
DROP_LAG = 2.0 * DROP_FALL + DROP_STANCE - PERIOD  # the dropped hop's apex-to-apex time, minus T
SOFT_LAG = SOFT_STANCE - STANCE  # every soft stance is longer by this


def test_model_md_figures_are_the_closed_form_rounded():
    assert (round(FALL, 7), round(STANCE, 7), round(PERIOD, 7), round(PEAK, 4)) == (0.1256989, 0.1149335, 0.3663312, 500.1928)
    assert (round(DROP_PEAK, 1), round(DROP_STANCE, 4), round(DROP_LAG * 1e3, 2)) == (607.8, 0.1116, 67.72)
    assert (round(SOFT_PEAK, 1), round(SOFT_STANCE, 4), round(SOFT_LAG * 1e3, 2)) == (390.8, 0.1711, 56.14)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("undisturbed", "drop", "soft"):
        for kind in ("passive", "force"):
            case = reference_case(name, kind)
            out[name, kind] = simulate_reference(case.plant, case.schedule, case.controller, 3 * T)
    return out


def test_passive_reference_matches_the_analytic_values(runs):
    expected = {
        "undisturbed": ([PEAK] * 3, [STANCE] * 3, [0.0, 0.0]),
        "drop": ([PEAK, DROP_PEAK, PEAK], [STANCE, DROP_STANCE, STANCE], [0.0, DROP_LAG]),
        "soft": ([PEAK, SOFT_PEAK, SOFT_PEAK], [STANCE, SOFT_STANCE, SOFT_STANCE], [0.0, SOFT_LAG]),
    }
    for name, (peaks, stances, lags) in expected.items():
        metrics = compute_metrics(runs[name, "passive"], NOMINAL)
        hops = metrics.hops[:3]
        assert [h.peak_force for h in hops] == pytest.approx(peaks, rel=0, abs=1e-7), name
        assert [h.stance_duration for h in hops] == pytest.approx(stances, rel=0, abs=1e-9), name
        assert [h.apex_lag for h in hops[:2]] == pytest.approx(lags, rel=0, abs=1e-9), name
        assert [h.apex_height for h in hops[:2]] == pytest.approx([Y0, Y0], rel=0, abs=1e-9), name


def test_passive_reference_conserves_energy(runs):
    for name in ("undisturbed", "drop", "soft"):
        energy = runs[name, "passive"]["plant.mechanical_energy"]
        assert energy.max() - energy.min() < 1e-8, name


def test_force_controlled_undisturbed_is_the_passive_hopper(runs):
    force, passive = runs["undisturbed", "force"], runs["undisturbed", "passive"]
    common = np.intersect1d(force.time, passive.time)
    assert len(common) > 2000
    y_force = np.interp(common, force.time, force["plant.body_height"])
    y_passive = np.interp(common, passive.time, passive["plant.body_height"])
    assert np.abs(y_force - y_passive).max() < 1e-8
    assert np.abs(force["plant.motor_angle"]).max() < 1e-8
    assert abs(force["plant.motor_work"][-1]) < 1e-9
    metrics = compute_metrics(force, NOMINAL, 25.0)
    assert metrics.motor_positive_work < 1e-9 and metrics.motor_negative_work > -1e-9


def test_reference_samples_are_dense_and_hold_every_event(runs):
    result = runs["drop", "force"]
    assert np.all(np.diff(result.time) > 0)
    assert np.diff(result.time).max() <= 5e-4 + 1e-12
    for event in result.events:
        assert np.min(np.abs(result.time - event.time)) < 1e-15
    assert result.time[-1] == pytest.approx(3 * T, abs=1e-15)


def test_overrides_reach_the_physics():
    case = reference_case("drop", "force", ["controller.force_kp=50", "plant.body_mass=12", "ground.drop_depth=0.02"])
    assert case.controller.force_kp == 50.0
    assert case.plant.body_mass == 12.0 and case.controller.body_mass == 12.0  # shared nominal parameter
    assert case.schedule.changes[0].surface.height == -0.02


@pytest.mark.parametrize(
    "args, message",
    [
        (("dorp", "force", []), "did you mean 'drop'"),
        (("drop", "forse", []), "did you mean 'force'"),
        (("drop", "force", ["controler.force_kp=1"]), "did you mean 'controller'"),
        (("drop", "force", ["controller.force_kpp=1"]), "did you mean 'force_kp'"),
        (("drop", "force", ["controller.force_kp=abc"]), "not a number"),
        (("drop", "force", ["controller.force_kp=nan"]), "not finite"),
        (("drop", "force", ["plant.body_mass=-1"]), "body_mass must be > 0, got -1.0"),
        (("drop", "passive", ["controller.force_kp=1"]), "none in this run"),
    ],
)
def test_bad_cases_are_refused_with_a_clear_message(args, message):
    with pytest.raises(ValueError, match=message):
        reference_case(*args)


def test_reference_refuses_inconsistent_arguments():
    with pytest.raises(ValueError, match="locked motor"):
        simulate_reference(PlantParameters(motor_locked=True), scenario("drop"), ForceControllerParameters(), 1.0)
    with pytest.raises(ValueError, match="stop_time"):
        simulate_reference(PlantParameters(motor_locked=True), scenario("drop"), None, math.nan)


def _reference_imports() -> dict[str, set[str]]:
    """Names the reference package imports from each physics package, read from its source."""
    import ast
    from pathlib import Path

    import cosim.analysis.reference as package

    imported: dict[str, set[str]] = {}
    for path in Path(package.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("plant", "controller", "ground"):
                imported.setdefault(node.module, set()).update(alias.name for alias in node.names)
            elif isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] in ("plant", "controller", "ground") for a in node.names), path
    return imported


def test_reference_imports_only_parameter_records_from_the_code_it_checks():
    """Parameter records only, and the two sampled laws, which are the objects of their own
    reference runs (they check the co-simulation chain, not the law: see ``reference/sampled.py``)."""
    imports = _reference_imports()
    assert imports == {
        "plant": {"PlantParameters"}, "ground": {"GroundSchedule"},
        "controller": {"ForceControllerParameters", "PredictiveControllerParameters", "PredictiveForceController",
                       "AdaptiveControllerParameters", "AdaptiveForceController"},
    }
    from pathlib import Path

    import cosim.analysis.reference as package

    for law in ("PredictiveForceController", "AdaptiveForceController"):
        users = [path.name for path in Path(package.__file__).parent.glob("*.py") if law in path.read_text()]
        assert users == ["sampled.py"], law


def test_reference_runs_none_of_the_code_it_checks(monkeypatch):
    """With the plant's stepper, the controller's law and profile and the ground's player all
    made to fail when used, the reference gives the same numbers: it reads parameter records
    and the schedule's data only, so an error in those packages cannot hide in it."""
    import controller
    import ground
    import plant

    schedule, parameters = scenario("drop"), ForceControllerParameters()
    before = simulate_reference(PlantParameters(), schedule, parameters, 1.2 * T)

    def refuse(*args, **kwargs):
        raise AssertionError("the reference ran code it is meant to check")

    for cls in (controller.ForceController, controller.NominalHopper, ground.GroundModel, plant.HopperPlant):
        for name, member in list(vars(cls).items()):
            if callable(member) or isinstance(member, property) or hasattr(member, "__set_name__"):
                monkeypatch.setattr(cls, name, refuse if callable(member) else property(refuse))
    for name in ("nominal", "with_bandwidths"):
        monkeypatch.setattr(ForceControllerParameters, name, refuse)
    monkeypatch.setattr(controller, "critically_damped_gains", refuse)
    after = simulate_reference(PlantParameters(), schedule, parameters, 1.2 * T)
    assert after.columns.keys() == before.columns.keys()
    for name, values in before.columns.items():
        np.testing.assert_array_equal(after[name], values, err_msg=name)


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_every_sample_of_the_reference_is_in_contact_exactly_when_the_leg_overlaps_the_ground(scenario):
    """Each sample carries the state and mode of its own segment: one just past a touchdown is
    in contact and pushes, one just past a liftoff is in flight (the columns are derived from
    state and mode separately, so a sample taken from the wrong segment shows here)."""
    case = reference_case(scenario, "passive")
    result = simulate_reference(case.plant, case.schedule, None, 3 * T)
    plant = case.plant
    overlap = (result["ground.ground_height"] + plant.actuator_rest_length + plant.spring_rest_length
               - result["plant.body_height"] + plant.output_radius / plant.gear_ratio * result["plant.motor_angle"])
    contact = result["plant.in_contact"] == 1.0
    assert np.all(contact[overlap > 1e-9]) and not np.any(contact[overlap < -1e-9])
    assert np.all(result["plant.spring_force"][overlap > 1e-9] > 0.0)
    assert contact.sum() > 100 and (~contact).sum() > 100


def test_a_sampled_laws_reference_applies_its_held_torque_clipped_and_records_its_plan():
    """The predictive law sampled and held on the reference's plant: the torque applied is the
    held command clipped at the motor's limit, and its desired force is the plan's."""
    from controller import PredictiveControllerParameters

    case = reference_case("drop", "predictive")
    limit = 6.0  # low enough that the drop's commands reach it
    plant = replace(case.plant, motor_torque_limit=limit)
    controller = replace(case.controller, motor_torque_limit=limit)
    assert isinstance(controller, PredictiveControllerParameters)
    result = simulate_reference(plant, case.schedule, controller, 1.5 * T,
                               ReferenceOptions(rtol=1e-6, atol=1e-8, controller_period=1e-3))  # loose: the columns' relations are exact
    commanded, applied = result["controller.motor_torque"], result["plant.applied_motor_torque"]
    assert np.array_equal(applied, np.clip(commanded, -limit, limit))
    assert np.abs(commanded).max() >= limit and applied.min() < 0.0 < applied.max()
    desired = result["controller.desired_force"]
    assert desired.min() >= 0.0 and desired.max() > 400.0
    assert set(np.unique(result["controller.mode"])) == {0.0, 1.0}
    # The command is held between samples: it changes only at multiples of the period (in flight it is 0).
    changed = result.time[1:][np.diff(commanded) != 0.0]
    assert np.allclose(changed / 1e-3, np.round(changed / 1e-3), rtol=0, atol=1e-9) and len(changed) > 100  # each sample of the stances
    # Every point of the sample grid is a sample (the events' instants come on top).
    grid = np.arange(int(1.5 * T / 5e-4) + 1) * 5e-4
    assert np.all(np.isin(np.round(grid, 12), np.round(result.time, 12)))


def test_reference_columns_are_named_as_the_cosimulations_and_derived_from_its_own_state():
    """The columns a comparison reads, under the co-simulation's names; the derived flags and
    torques computed here again from the state columns (docs/physics.md section 1). Its own run,
    not the module's: mutmut credits a module fixture's work to the first test that asks for it."""
    case = reference_case("soft", "force")
    result = simulate_reference(case.plant, case.schedule, case.controller, 2 * T)
    assert {"plant.body_height", "plant.motor_angle", "plant.spring_force", "plant.applied_motor_torque", "plant.actuator_length",
            "plant.actuator_out_of_travel", "ground.ground_height", "ground.ground_compliance", "controller.motor_torque",
            "controller.desired_force", "controller.mode"} <= set(result.columns)
    plant = PlantParameters()
    rho = plant.output_radius / plant.gear_ratio
    length = result["plant.actuator_length"]
    assert np.allclose(length, plant.actuator_rest_length + rho * result["plant.motor_angle"], atol=1e-15)
    out_of_travel = ((length < 0.0) | (length > plant.actuator_max_length)).astype(float)
    assert result["plant.actuator_out_of_travel"].dtype == np.float64 and np.array_equal(result["plant.actuator_out_of_travel"], out_of_travel)
    applied = result["plant.applied_motor_torque"]
    assert np.all(np.abs(applied) <= plant.motor_torque_limit) and applied.min() < 0 < applied.max()
    assert set(np.unique(result["ground.ground_compliance"])) == {0.0, scenario("soft").changes[0].surface.compliance}
    # The force law's desired force is its nominal profile in stance: zero at both ends of the stance.
    assert result["controller.desired_force"].max() > 400.0 and result["controller.desired_force"].min() >= 0.0
    # The first row is the start's: at the apex, in flight, nothing asked of the leg yet.
    assert (result.time[0], result["controller.mode"][0], result["controller.desired_force"][0]) == (0.0, 0.0, 0.0)
