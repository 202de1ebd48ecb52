"""The built FMUs through fmpy: standards, simulation alone, state, errors, portability."""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from support.slaves import instantiate

from controller import ForceController, NominalHopper

NOMINAL = NominalHopper()
T = NOMINAL.period


def test_every_fmu_passes_fmpy_validation(built_fmus):
    python = {"HopperPlant", "Ground", "ForceController", "PredictiveController", "Sensors", "AdaptiveController"}
    assert set(built_fmus) == python | {f"{name}3" for name in python} | {"ForceControllerC", "ForceControllerC3"}
    for name, path in built_fmus.items():
        assert validate_fmu(str(path)) == [], name


def test_model_descriptions_declare_units_state_and_structure(built_fmus):
    plant = read_model_description(str(built_fmus["HopperPlant"]))
    assert plant.coSimulation.canGetAndSetFMUstate and plant.coSimulation.canSerializeFMUstate
    units = {u.name for u in plant.unitDefinitions}
    variables = {v.name: v for v in plant.modelVariables}
    assert variables["spring_force"].unit == "N" and variables["reflected_inertia"].unit == "kg.m2"
    assert {v.unit for v in plant.modelVariables if v.type == "Real"} <= units
    assert all(output.dependencies == [] for output in plant.outputs)  # no direct feedthrough
    controller = read_model_description(str(built_fmus["ForceController"]))
    inputs = {v.name for v in controller.modelVariables if v.causality == "input"}
    for output in controller.outputs:
        assert {d.name for d in output.dependencies} == inputs
    assert float(plant.defaultExperiment.stopTime) == pytest.approx(3 * T, abs=1e-6)


def simulate_passive_plant(path, step):
    return simulate_fmu(str(path), start_values={"motor_locked": True}, step_size=step, output_interval=step,
                        stop_time=3 * T + 0.05, output=["body_height", "stance_peak_force", "last_apex_time",
                                                        "last_apex_height", "apex_count", "last_touchdown_time"])


def test_locked_plant_alone_reproduces_the_passive_hopper_at_any_step(built_fmus):
    results = {step: simulate_passive_plant(built_fmus["HopperPlant"], step) for step in (1e-2, 1e-3, 1e-4)}
    for result in results.values():
        assert result["apex_count"][-1] == 3
        assert result["last_apex_time"][-1] == pytest.approx(3 * T, abs=1e-12)
        assert result["last_apex_height"][-1] == pytest.approx(0.2275, abs=1e-12)
        assert result["stance_peak_force"].max() == pytest.approx(NOMINAL.peak_force, abs=1e-9)
        assert result["last_touchdown_time"][-1] == pytest.approx(2 * T + NOMINAL.fall_time, abs=1e-12)
    # Identical whatever the communication step: the exact stepper locates events inside steps.
    finals = [tuple(result[name][-1] for name in ("last_apex_time", "last_apex_height", "stance_peak_force"))
              for result in results.values()]
    for other in finals[1:]:
        assert other == pytest.approx(finals[0], abs=1e-9)


def test_ground_and_controller_simulate_alone(built_fmus):
    ground = simulate_fmu(str(built_fmus["Ground"]), start_values={"scenario": "soft"}, stop_time=0.5, step_size=1e-3,
                          output_interval=1e-3)
    assert np.all(ground["ground_height"] == 0.0) and np.all(ground["ground_compliance"] == 0.0)  # no liftoff seen
    controller = simulate_fmu(str(built_fmus["ForceController"]), stop_time=0.5, step_size=1e-3, output_interval=1e-3)
    law = ForceController()
    expected = [law(t, 0.0, 0.0, 0.0, 0.0).motor_torque for t in controller["time"]]
    assert controller["motor_torque"] == pytest.approx(expected, abs=1e-12)


def test_state_save_step_restore_step_gives_the_same_result_twice(built_fmus):
    fmu, vr, directory = instantiate(built_fmus["HopperPlant"])
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t, h = 0.0, 1e-3
        for _ in range(100):  # the toe touches down at 0.115 s under this torque: after the save
            fmu.setReal([vr["motor_torque"]], [0.3])
            fmu.doStep(t, h)
            t += h
        described = read_model_description(str(built_fmus["HopperPlant"])).modelVariables
        reals = [v.valueReference for v in described if v.causality == "output" and v.type == "Real"]
        counts = [v.valueReference for v in described if v.causality == "output" and v.type == "Integer"]
        flags = [v.valueReference for v in described if v.causality == "output" and v.type == "Boolean"]
        assert fmu.getInteger([vr["touchdown_count"]]) == [0]
        state = fmu.getFMUstate()
        serialized = fmu.serializeFMUstate(state)

        def advance():
            time = t
            for _ in range(70):
                fmu.setReal([vr["motor_torque"]], [-0.2])
                fmu.doStep(time, h)
                time += h
            return fmu.getReal(reals), fmu.getInteger(counts), fmu.getBoolean(flags)

        first = advance()
        fmu.setFMUstate(state)
        second = advance()
        fmu.setFMUstate(fmu.deSerializeFMUstate(serialized))
        third = advance()
        # Every output, the event counters and the exact event times included.
        assert first == second == third
        assert fmu.getInteger([vr["touchdown_count"]]) == [1]  # the touchdown happened inside the repeated stretch
        fmu.freeFMUstate(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


def test_errors_are_logged_with_component_time_and_values(built_fmus):
    messages = []
    description = read_model_description(str(built_fmus["HopperPlant"]))
    directory = extract(str(built_fmus["HopperPlant"]))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="plant")
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    def logger(env, name, status, category, message):
        messages.append((name.decode(), status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    try:
        fmu.instantiate(loggingOn=True, callbacks=callbacks)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["motor_torque"]], [float("nan")])
        with pytest.raises(FMICallException) as error:
            fmu.doStep(0.0, 1e-3)
        assert error.value.status == 2  # fmi2Discard: the state is unchanged, a master may retry
        assert any(status == 3 and "plant at t = 0.0 s" in text and "motor_torque = nan" in text
                   for _, status, text in messages), messages
        fmu.setReal([vr["motor_torque"]], [0.0])
        fmu.doStep(0.0, 1e-3)  # the refused step left the FMU usable
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


PORTABLE_RUN = textwrap.dedent(
    """
    import importlib.machinery, json, sys, tempfile
    from pathlib import Path
    fmu = Path(sys.argv[1]).resolve()
    allowed = None

    class OnlyFromTheFmu:
        # Refuse the physics packages from anywhere but the FMU's own resources.
        names = {"plant", "ground", "controller", "hopper_fmu_support"}
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] not in self.names or "." in name:
                return None
            spec = importlib.machinery.PathFinder.find_spec(name, path)
            origin = getattr(spec, "origin", None) or ""
            if spec is None or "resources" not in origin or not origin.startswith(tempfile.gettempdir()):
                raise ImportError(f"{name} would come from {origin!r}, not from the FMU")
            return spec

    sys.meta_path.insert(0, OnlyFromTheFmu())
    from fmpy import simulate_fmu
    result = simulate_fmu(str(fmu), start_values={"motor_locked": True}, stop_time=0.4, step_size=1e-2,
                          output=["last_apex_height", "apex_count"])
    print(json.dumps({"apex_count": int(result["apex_count"][-1]), "height": float(result["last_apex_height"][-1]),
                      "plant": sys.modules["plant"].__file__}))
    """
)


def test_an_fmu_copied_outside_the_repo_runs_from_its_own_resources(built_fmus, tmp_path):
    copy = tmp_path / "elsewhere" / "HopperPlant.fmu"
    copy.parent.mkdir()
    shutil.copy2(built_fmus["HopperPlant"], copy)
    script = tmp_path / "run.py"
    script.write_text(PORTABLE_RUN)
    scratch = tmp_path / "scratch"  # fmpy extracts the FMU below TMPDIR
    scratch.mkdir()
    environment = {**os.environ, "TMPDIR": str(scratch)}
    run = subprocess.run([sys.executable, "-I", str(script), str(copy)], cwd=copy.parent, capture_output=True,
                         text=True, env=environment)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["apex_count"] == 1 and report["height"] == pytest.approx(0.2275, abs=1e-12)
    assert report["plant"].startswith(str(scratch)) and "/resources/plant/" in report["plant"]


def test_built_fmus_carry_their_source_digest(built_fmus):
    from fmus.packaging import FMUS, is_fresh

    for spec in FMUS:
        assert is_fresh(built_fmus[spec.model_name], spec)
        with zipfile.ZipFile(built_fmus[spec.model_name]) as archive:
            names = archive.namelist()
        if spec.kind in ("c", "c3"):
            continue
        assert f"resources/{spec.package}/__init__.py" in names
        assert not any("__pycache__" in n for n in names)
