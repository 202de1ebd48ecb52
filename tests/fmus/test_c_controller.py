"""ForceControllerC.fmu: the force controller in C, interchangeable with the Python one."""

import re
import zipfile

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.cli import main
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system


@pytest.fixture
def c_fmu(built_fmus):
    return built_fmus["ForceControllerC"]


def test_only_the_model_knows_the_variables_by_name():
    """The C glue is generic: instance.c and the FMI 2 and FMI 3 glue name no variable of the
    controller, so another model can stand behind them (only model.c reads the table)."""
    from fmus.adapters import force_controller_fmu as table
    from fmus.packaging.specs import C_DIR

    names = [var.name for var in table.PARAMETERS + table.INPUTS + table.OUTPUTS]
    for generic in ("instance.h", "instance.c", "fmi2_glue.c", "fmi3_glue.c"):
        # The code without its comments and string literals ("event mode" is not the output mode).
        code = re.sub(r'/\*.*?\*/|"(?:\\.|[^"\\])*"', " ", (C_DIR / generic).read_text(), flags=re.S)
        assert [name for name in names if re.search(rf"\b(IX_|VR_)?{name}\b", code)] == [], generic
    model = (C_DIR / "model.c").read_text()
    assert [name for name in names if f"IX_{name}" not in model] == []


def test_it_is_a_valid_fmu_without_python(c_fmu):
    assert validate_fmu(str(c_fmu)) == []
    with zipfile.ZipFile(c_fmu) as archive:
        names = archive.namelist()
        binary = archive.read("binaries/linux64/ForceControllerC.so")
    assert not any(name.startswith("resources/") and name.endswith(".py") for name in names)
    assert b"libpython" not in binary and b"Py_Initialize" not in binary and b"PyObject" not in binary


@pytest.fixture(scope="module")
def python_runs(built_fmus):
    build = next(iter(built_fmus.values())).parent
    return {(scenario, coupling): Master(prepare_system(scenario, "force", coupling=coupling), build_dir=build).run()
            for scenario in ("undisturbed", "drop", "soft") for coupling in ("gauss-seidel", "jacobi")}


@pytest.mark.parametrize("controller", ["force-c", "force-c3"])
@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("scenario", ["undisturbed", "drop", "soft"])
def test_results_equal_the_python_controller_bit_for_bit(built_fmus, python_runs, scenario, coupling, controller):
    """The README's claim for the C controller in FMI 2 and FMI 3: the same bits as the Python
    one on every scenario in both couplings (same formulas, same order of operations)."""
    build = next(iter(built_fmus.values())).parent
    python = python_runs[scenario, coupling]
    native = Master(prepare_system(scenario, controller, coupling=coupling), build_dir=build).run()
    assert python.columns.keys() == native.columns.keys()
    assert python.time.tobytes() == native.time.tobytes()
    for name in python.columns:
        assert python[name].tobytes() == native[name].tobytes(), name


def test_cli_swaps_with_one_option(tmp_path, built_fmus, monkeypatch, capsys):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    assert main(["run", "drop", "--controller", "force-c", "--stop-time", "0.5", "--output", str(tmp_path / "c.csv")]) == 0
    assert main(["run", "drop", "--controller", "force", "--stop-time", "0.5", "--output", str(tmp_path / "p.csv")]) == 0
    assert (tmp_path / "c.csv").read_bytes() == (tmp_path / "p.csv").read_bytes()


def test_state_save_restore_and_serialization(c_fmu, fmu_handle):
    unit = fmu_handle(c_fmu)
    unit.initialize()
    fmu, vr = unit.fmu, unit.vr
    inputs = [vr[n] for n in ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")]
    t = 0.0
    for _ in range(130):
        fmu.setReal(inputs, [0.0, 0.0, 0.01, 0.0])
        fmu.doStep(t, 1e-3)
        t += 1e-3
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)

    def advance():
        time = t
        out = []
        for _ in range(20):
            fmu.setReal(inputs, [0.004, 0.2, 0.0, 1.0])
            fmu.doStep(time, 1e-3)
            time += 1e-3
            out.append(tuple(fmu.getReal([vr["motor_torque"], vr["desired_force"]])) + tuple(fmu.getInteger([vr["mode"]])))
        return out

    first = advance()
    fmu.setFMUstate(state)
    second = advance()
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    third = advance()
    assert first == second == third and first[0][2] == 1
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)


def expect_error(unit, call, fragment, status=3):
    with pytest.raises(FMICallException) as error:
        call()
    assert error.value.status == status
    assert any(fragment in text for _, text in unit.messages), unit.messages


def test_the_call_sequence_is_enforced(c_fmu, fmu_handle):
    unit = fmu_handle(c_fmu, "strict")
    fmu, vr = unit.fmu, unit.vr
    expect_error(unit, lambda: fmu.doStep(0.0, 1e-3), "fmi2DoStep: not allowed in state Instantiated")
    expect_error(unit, lambda: fmu.exitInitializationMode(), "fmi2ExitInitializationMode: not allowed in state Instantiated")
    expect_error(unit, lambda: fmu.getReal([vr["motor_torque"]]), "fmi2GetReal: not allowed in state Instantiated")
    unit.initialize()
    expect_error(unit, lambda: fmu.setReal([vr["force_kp"]], [1.0]), "is fixed after initialization")
    expect_error(unit, lambda: fmu.getReal([999]), "no Real variable with value reference 999")
    expect_error(unit, lambda: fmu.setBoolean([0], [True]), "fmi2SetBoolean: the FMU has no variables of this type")
    expect_error(unit, lambda: fmu.enterInitializationMode(), "not allowed in state StepComplete")
    expect_error(unit, lambda: fmu.doStep(0.0, -1.0), "invalid step")
    fmu.setReal([vr["motor_velocity"]], [float("nan")])
    expect_error(unit, lambda: fmu.doStep(0.0, 1e-3), "invalid input, step refused: motor_velocity = nan", status=2)
    fmu.setReal([vr["motor_velocity"]], [0.0])
    fmu.doStep(0.0, 1e-3)  # still usable after every refused call
    fmu.terminate()
    expect_error(unit, lambda: fmu.doStep(1e-3, 1e-3), "not allowed in state Terminated")


def test_invalid_parameters_fail_initialization_with_the_reason(c_fmu, fmu_handle):
    unit = fmu_handle(c_fmu, "bad")
    fmu, vr = unit.fmu, unit.vr
    fmu.setReal([vr["force_kp"]], [-1.0])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    expect_error(unit, fmu.exitInitializationMode, "bad at t = 0 s: invalid parameter: ForceControllerParameters.force_kp must be >= 0, got -1")


def test_a_wrong_guid_is_refused(c_fmu):
    from conftest import FmuHandle

    with pytest.raises(Exception, match="Failed to instantiate"):
        FmuHandle(c_fmu, "guid", guid="{00000000-0000-0000-0000-000000000000}")
