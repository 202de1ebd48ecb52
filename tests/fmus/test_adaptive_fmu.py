"""``AdaptiveController.fmu``: the adaptive law through FMI, what reaches it, its state."""

import shutil

import numpy as np
import pytest
from fmpy import read_model_description
from support.physics_loop import run_adaptive
from support.slaves import instantiate

from controller import AdaptiveControllerParameters, NominalHopper
from cosim.engine.master import Master
from cosim.errors import SystemDescriptionError
from cosim.hopper.systems import prepare_system
from ground import scenario
from plant import PlantParameters
from plant.sensors import ChannelErrors, SensorParameters

T = NominalHopper().period
MEASUREMENTS = {"spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"}
ESTIMATES = {"mass_estimate": "kg", "force_offset_estimate": "N", "reflected_inertia_estimate": "kg.m2",
             "ground_height_estimate": "m", "ground_compliance_estimate": "m/N", "body_height_estimate": "m"}


def test_it_reads_the_four_measurements_and_tells_its_estimates(built_fmus):
    ours = read_model_description(str(built_fmus["AdaptiveController"]))
    predictive = read_model_description(str(built_fmus["PredictiveController"]))
    variables = {v.name: v for v in ours.modelVariables}
    assert {n for n, v in variables.items() if v.causality == "input"} == MEASUREMENTS
    outputs = {n for n, v in variables.items() if v.causality == "output"}
    assert {v.name for v in predictive.modelVariables if v.causality == "output"} <= outputs
    for name, unit in ESTIMATES.items():
        assert variables[name].causality == "output" and variables[name].unit == unit, name
    assert variables["contact_estimate"].type == "Integer"
    assert "measurement_delay_steps" not in variables  # it dates its measurements at the point
    assert variables["force_noise"].unit == "N" and variables["offset_samples"].type == "Integer"
    assert ours.coSimulation.canGetAndSetFMUstate and ours.coSimulation.canSerializeFMUstate


@pytest.mark.parametrize("sensors", [False, True])
def test_no_ground_variable_and_no_true_plant_value_reaches_it(sensors):
    """The wiring of a robustness run on a robot that is not the model: the controller's inputs
    are the four measurements (from the plant, or the Sensors FMU's readings of them), and its
    start values keep the nominal model whatever the plant's are."""
    box = ["plant.body_mass=11", "plant.spring_stiffness=9000", "plant.reflected_inertia=2", "ground.drop_depth=0.03"]
    system = prepare_system("drop", "adaptive", assignments=box, sensors=sensors)
    into = [c for c in system.connections if c.target_instance == "controller"]
    source = "sensors" if sensors else "plant"
    expected = {(source, f"measured_{name}" if sensors else name, name) for name in MEASUREMENTS}
    assert {(c.source_instance, c.source_variable, c.target_variable) for c in into} == expected
    controller = next(c for c in system.components if c.name == "controller")
    assert not {"body_mass", "spring_stiffness", "reflected_inertia"} & set(controller.start)


def test_the_fmu_is_the_law_and_a_restored_state_replays_it(built_fmus):
    """A heavier robot behind noisy sensors: its measurements played into the FMU give the
    in-process law's torques and estimates (to the round-off of the FMU's clock); a state saved
    mid-run, in memory and serialized, replays the same bit for bit."""
    h = 1e-3
    noisy = SensorParameters(channels={"spring_deflection": ChannelErrors(offset=1e-4, noise=5e-5)}, encoder_counts=4096)
    run = run_adaptive(PlantParameters(body_mass=11.0), scenario("drop"), AdaptiveControllerParameters(), h, int(3 * T / h), noisy)
    fmu, vr, directory = instantiate(built_fmus["AdaptiveController"], "controller")
    ins = [vr[n] for n in ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")]
    outs = [vr[n] for n in ("motor_torque", "mass_estimate", "force_offset_estimate", "body_height_estimate")]
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        def play(first: int, count: int) -> list:
            seen = []
            for t, *measured in run["inputs"][first:first + count]:
                fmu.setReal(ins, measured)
                seen.append(fmu.getReal(outs) + fmu.getInteger([vr["contact_estimate"]]))
                fmu.doStep(t, h)
            return seen

        start = play(0, 450)  # inside the second stance, the first fit done
        state = fmu.getFMUstate()
        serialized = fmu.serializeFMUstate(state)
        first = play(450, 300)
        fmu.setFMUstate(state)
        second = play(450, 300)
        fmu.setFMUstate(fmu.deSerializeFMUstate(serialized))
        third = play(450, 300)
        assert first == second == third
        seen = np.array(start + first)
        for column, name in enumerate(("motor_torque", "mass_estimate", "force_offset_estimate", "body_height_estimate",
                                       "contact_estimate")):
            np.testing.assert_allclose(seen[:, column], run[name][:750], rtol=1e-9, atol=1e-9, err_msg=name)
        fmu.freeFMUstate(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


def test_in_the_cosimulation_it_finds_the_mass_and_the_offset(built_fmus):
    """Through the master with the Sensors FMU (Gauss-Seidel): a 10 % heavier body and +1 N on
    the force measurement; the estimates are outputs a user can plot."""
    system = prepare_system("undisturbed", "adaptive", step_size=1e-3, stop_time=2.0, sensors=True,
                            assignments=["plant.body_mass=11", "sensors.spring_deflection_offset=1e-4",
                                         "sensors.spring_deflection_noise=5e-5"])
    result = Master(system, build_dir=built_fmus["AdaptiveController"].parent).run()
    assert result["controller.mass_estimate"][-1] == pytest.approx(11.0, rel=3e-3)
    assert result["controller.force_offset_estimate"][-1] == pytest.approx(1.0, abs=0.05)
    assert np.abs(result["controller.body_height_estimate"] - result["plant.body_height"]).max() < 1e-3


def test_jacobi_is_refused_with_the_reason():
    with pytest.raises(SystemDescriptionError, match="adaptive law .* under the jacobi coupling"):
        prepare_system("drop", "adaptive", coupling="jacobi")


def test_the_one_fmu_export_says_why_it_cannot_carry_it(tmp_path, capsys, built_fmus, monkeypatch):
    from cosim.cli import main

    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(built_fmus["AdaptiveController"].parent))
    assert main(["export-fmu", "--scenario", "soft", "--controller", "adaptive", "--output", str(tmp_path / "A.fmu")]) == 2
    assert "the container steps its parts as the jacobi coupling" in capsys.readouterr().err
    assert not (tmp_path / "A.fmu").exists()
