"""FMI 3.0: ForceControllerC3.fmu and the master's FMI 3 path."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from controller import ForceController
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system


@pytest.fixture
def build(built_fmus):
    return next(iter(built_fmus.values())).parent


def test_the_fmi3_controller_is_valid_and_simulates_alone(built_fmus):
    path = built_fmus["ForceControllerC3"]
    assert validate_fmu(str(path)) == []
    result = simulate_fmu(str(path), stop_time=0.4, step_size=1e-3, output_interval=1e-3)
    law = ForceController()
    assert result["motor_torque"] == pytest.approx([law(t, 0.0, 0.0, 0.0, 0.0).motor_torque for t in result["time"]], abs=1e-12)


# The FMI 3 controller among FMI 2 components, bit for bit: tests/fmus/test_c_controller.py.


def test_fmi3_state_save_and_restore_through_the_master(build):
    # Discard retries save and restore every component's state at every step: FMI 2 and FMI 3.
    plain = Master(prepare_system("drop", "force-c3", stop_time=0.5), build_dir=build).run()
    saved = Master(prepare_system("drop", "force-c3", stop_time=0.5), build_dir=build, discard_retries=1).run()
    assert np.array_equal(plain["plant.body_height"], saved["plant.body_height"])


def test_the_fmi3_call_sequence_is_enforced(built_fmus, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    path = built_fmus["ForceControllerC3"]
    description = read_model_description(str(path))
    directory = extract(str(path), unzipdir=str(tmp_path / "unzipped"))  # not a folder of its own in $TMPDIR
    messages = []
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=directory,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="strict3")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message: messages.append(message.decode()))
    try:
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, 1e-3)
        assert any("fmi3DoStep: not allowed in state Instantiated" in m for m in messages)
        with pytest.raises(FMICallException):
            fmu.getFloat32([1])
        assert any("fmi3GetFloat32: not supported by this FMU" in m for m in messages)
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 1e-3)
        assert fmu.getFloat64([0]) == [pytest.approx(1e-3)]  # the independent variable, time
        with pytest.raises(FMICallException):
            fmu.getFloat64([999])
        assert any("fmi3GetFloat64: no Float64 variable with value reference 999" in m for m in messages)
        velocity = next(v.valueReference for v in description.modelVariables if v.name == "motor_velocity")
        fmu.setFloat64([velocity], [float("inf")])
        with pytest.raises(FMICallException) as refused:
            fmu.doStep(1e-3, 1e-3)
        assert refused.value.status == 2  # fmi3Discard: the same step may be retried
        assert any("invalid input, step refused: motor_velocity = inf" in m for m in messages)
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_fmi3_state_is_restored_exactly(built_fmus):
    """Save the FMI 3 controller's state, step it on, restore it and step again: the same
    outputs. (Discard retries save states at every step but restore only after a Discard.)"""
    from cosim.fmi import open_fmu_component

    unit = open_fmu_component("controller", built_fmus["ForceControllerC3"])
    inputs = ["spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"]
    outputs = ["motor_torque", "desired_force", "mode"]
    unit.instantiate()
    try:
        unit.setup(0.0, 1.0)
        unit.exit_initialization()
        write, read = unit.writer(inputs), unit.reader(outputs)
        time = 0.0
        for _ in range(130):  # into the first stance window
            write([0.004, 0.1, 0.0, 0.0])
            unit.do_step(time, 1e-3)
            time += 1e-3
        saved = unit.save_state()
        at_save = tuple(read())

        def advance(start):
            seen, t = [], start
            for k in range(20):
                write([0.004 + 1e-4 * k, 0.2, 0.01 * k, 1.0])
                unit.do_step(t, 1e-3)
                t += 1e-3
                seen.append(tuple(read()))
            return seen

        first = advance(time)
        assert tuple(read()) != at_save
        unit.restore_state(saved)
        # The inputs and the clock come back: the outputs read before any new step are those at
        # the save (the law is memoryless, so stepping on with the same inputs repeats too).
        assert tuple(read()) == at_save
        second = advance(time)
        assert first == second and first[0][2] == 1 and len(set(first)) == 20  # force mode, changing outputs
        unit.discard_state(saved)
    finally:
        unit.free()
