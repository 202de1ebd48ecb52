"""``PredictiveController.fmu``: the law through FMI, its interface, its memory in the FMU state."""

import shutil

import numpy as np
from fmpy import read_model_description
from support.physics_loop import run_predictive
from support.slaves import instantiate

from controller import NominalHopper, PredictiveControllerParameters
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
from ground import scenario
from plant import PlantParameters

T = NominalHopper().period
MEASUREMENTS = {"spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"}


def test_it_takes_the_thesis_controllers_interface_and_no_ground_variable(built_fmus):
    ours = read_model_description(str(built_fmus["PredictiveController"]))
    thesis = read_model_description(str(built_fmus["ForceController"]))
    inputs = {v.name for v in ours.modelVariables if v.causality == "input"}
    assert inputs == MEASUREMENTS == {v.name for v in thesis.modelVariables if v.causality == "input"}
    outputs = {v.name for v in ours.modelVariables if v.causality == "output"}
    assert {v.name for v in thesis.modelVariables if v.causality == "output"} <= outputs
    names = {v.name for v in ours.modelVariables}
    assert not any("ground" in name or "compliance" in name or "scenario" in name for name in names), names
    assert ours.coSimulation.canGetAndSetFMUstate and ours.coSimulation.canSerializeFMUstate
    units = {v.name: v.unit for v in ours.modelVariables}
    assert units["force_bandwidth"] == "Hz" and units["body_height_estimate"] == "m"


def test_the_fmu_is_the_law_and_a_restored_state_replays_it(built_fmus):
    """The drop run's measurements played into the FMU give the in-process law's torques (to the
    round-off of the FMU's clock, which adds the steps up); a state saved mid-run (in memory and
    serialized) and restored replays the same, bit for bit."""
    h = 1e-3
    run = run_predictive(PlantParameters(), scenario("drop"), PredictiveControllerParameters(), h, int(3 * T / h))
    inputs = run["inputs"]
    fmu, vr, directory = instantiate(built_fmus["PredictiveController"], "controller")
    ins = [vr[n] for n in ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")]
    outs = [vr[n] for n in ("motor_torque", "body_height_estimate", "desired_force")]
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        def play(first: int, count: int) -> list:
            seen = []
            for t, *measured in inputs[first:first + count]:
                fmu.setReal(ins, measured)
                seen.append(fmu.getReal(outs))
                fmu.doStep(t, h)
            return seen

        start = play(0, 500)  # into the drop hop's flight, where the search is about to start
        state = fmu.getFMUstate()
        serialized = fmu.serializeFMUstate(state)
        first = play(500, 200)
        fmu.setFMUstate(state)
        second = play(500, 200)
        fmu.setFMUstate(fmu.deSerializeFMUstate(serialized))
        third = play(500, 200)
        assert first == second == third
        torques = [row[0] for row in start + first]
        np.testing.assert_allclose(np.array(torques), run["motor_torque"][:700], rtol=1e-9, atol=1e-9)
        fmu.freeFMUstate(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


def test_in_the_cosimulation_it_knows_where_the_body_is(built_fmus):
    """Through the master (Gauss-Seidel, the plant's outputs of the same instant): the law's
    dead-reckoned body height follows the plant's."""
    system = prepare_system("drop", "predictive", step_size=1e-3)
    result = Master(system, build_dir=built_fmus["PredictiveController"].parent).run()
    error = np.abs(result["controller.body_height_estimate"] - result["plant.body_height"]).max()
    assert error < 2e-5, error
    nominal = NominalHopper().body_height_array(result.time)
    assert np.abs(result["plant.body_height"] - nominal).max() < 0.012
