"""Our loader serves the Python FMUs' gets and sets of inputs and published outputs from C.

Through fmpy's ctypes calls into the built FMUs (FMI 2 and FMI 3): a get or a set the loader
serves must not enter Python, and must give what Python would; a call that may change the
outputs must make the next get of them ask Python again; the FMU state, a reset and a set
mixing inputs with parameters keep the inputs Python and the host see the same. Python's
entries are counted on the FMU's own class (the one the FMU's script defines), so what is
counted is what pythonfmu calls.
"""

from __future__ import annotations

import shutil
import sys
from collections import Counter

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmus.packaging.python_fmu import script_module
from fmus.packaging.specs import FMUS


class Opened:
    """One instance of a built FMU through fmpy, initialized, with its Python entries counted."""

    def __init__(self, path, name: str) -> None:
        self.description = read_model_description(str(path))
        self.folder = extract(str(path))
        self.fmi3 = self.description.fmiVersion.startswith("3")
        kind = FMU3Slave if self.fmi3 else FMU2Slave
        self.slave = kind(guid=self.description.guid, unzipDirectory=self.folder, instanceName=name,
                          modelIdentifier=self.description.coSimulation.modelIdentifier)
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.slave.instantiate()
        spec = next(s for s in FMUS if s.model_name == name)
        self.fmu_class = getattr(sys.modules[script_module(spec)], name)
        self.entries = Counter()
        self._patched = {}
        for method in ("read", "write", "do_step", "_set_fmu_state", "exit_initialization_mode"):
            original = getattr(self.fmu_class, method)
            self._patched[method] = self.fmu_class.__dict__.get(method)

            def counted(instance, *arguments, _original=original, _method=method):
                self.entries[_method] += 1
                return _original(instance, *arguments)

            setattr(self.fmu_class, method, counted)
        if not self.fmi3:
            self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def reals(self, *names):
        get = self.slave.getFloat64 if self.fmi3 else self.slave.getReal
        return list(get([self.vr[n] for n in names]))

    def set_reals(self, **values):
        put = self.slave.setFloat64 if self.fmi3 else self.slave.setReal
        put([self.vr[n] for n in values], list(values.values()))

    def step(self, time: float, size: float = 1e-3):
        self.slave.doStep(time, size)

    def close(self):
        for method, original in self._patched.items():
            if original is None:
                delattr(self.fmu_class, method)
            else:
                setattr(self.fmu_class, method, original)
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


@pytest.fixture
def opened(built_fmus):
    made = []

    def open_fmu(name: str) -> Opened:
        made.append(Opened(built_fmus[name], name))
        return made[-1]

    yield open_fmu
    for fmu in made:
        fmu.close()


PLANT_OUTPUTS = ("body_height", "body_velocity", "spring_force", "motor_angle", "toe_height")


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_plant_step_enters_python_once_and_its_outputs_are_served(opened, name):
    plant = opened(name)
    plant.entries.clear()
    plant.set_reals(motor_torque=2.0, ground_height=0.0, ground_compliance=0.0)
    plant.step(0.0)
    served = plant.reals(*PLANT_OUTPUTS, "motor_torque")
    assert plant.entries == Counter(do_step=1), "the set and the get went through Python"
    # What Python computes for the same values, asked of Python itself.
    instance = next(iter(_instances(plant.fmu_class)))
    row = dict(zip(instance._row_names, instance._output_row()))
    assert served == [row[n] for n in PLANT_OUTPUTS] + [2.0]
    assert served[0] != 0.2275, "the step did not move the body"


@pytest.mark.parametrize("name", ["Ground", "Ground3"])
def test_a_set_makes_a_feedthrough_fmu_compute_its_outputs_once_more(opened, name):
    ground = opened(name)
    ground.entries.clear()
    first = ground.reals("ground_height", "ground_compliance")
    again = ground.reals("ground_height")
    assert ground.entries["read"] == 1, "outputs known since the last get must be served"
    ground.set_reals(toe_height=0.5)
    moved = ground.reals("ground_height", "toe_height")
    assert ground.entries["read"] == 2, "a set of an input must make the next get ask Python"
    assert moved[1] == 0.5 and again == first[:1]
    ground.step(0.0)
    ground.reals("ground_height")
    assert ground.entries["read"] == 3, "a step must make the next get ask Python"


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_restored_state_restores_the_inputs_the_host_reads(opened, name):
    plant = opened(name)
    plant.set_reals(motor_torque=1.5)
    state = plant.slave.getFMUState()
    plant.set_reals(motor_torque=-3.0)
    plant.step(0.0)
    assert plant.reals("motor_torque") == [-3.0]
    stepped = plant.reals("body_height")
    plant.slave.setFMUState(state)
    assert plant.reals("motor_torque") == [1.5]
    assert plant.reals("body_height") == [0.2275] != stepped
    plant.step(0.0)  # Python stepped with the restored torque, not the one set before
    instance = next(iter(_instances(plant.fmu_class)))
    assert instance.motor_torque == 1.5
    plant.slave.freeFMUState(state)


@pytest.mark.parametrize("name", ["ForceController", "ForceController3"])
def test_a_set_of_an_input_with_a_parameter_goes_to_python_and_stays_consistent(opened, name):
    controller = opened(name)
    controller.entries.clear()
    controller.set_reals(spring_deflection=0.01, spring_stiffness=1.0e4)  # an input and a parameter: Python's
    assert controller.entries["write"] == 1
    assert controller.reals("spring_deflection") == [0.01]
    controller.set_reals(spring_deflection=0.02)
    assert controller.entries["write"] == 1
    torque = controller.reals("motor_torque")
    instance = next(iter(_instances(controller.fmu_class)))
    assert instance.spring_deflection == 0.02 and torque == [instance._output().motor_torque]


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_reset_shares_a_new_table_with_the_start_values(opened, name):
    plant = opened(name)
    plant.set_reals(motor_torque=4.0)
    plant.step(0.0)
    plant.slave.reset()
    assert plant.reals("motor_torque", "body_height") == [0.0, 0.2275]
    plant.entries.clear()
    plant.set_reals(motor_torque=1.0)
    plant.reals("motor_torque")
    assert plant.entries["write"] == plant.entries["read"] == 0, "the new adapter's table is not served"


def test_a_table_the_loader_cannot_check_is_not_used(opened, monkeypatch):
    plant = opened("HopperPlant")  # brings the FMU's support module in
    support = sys.modules["hopper_fmu_support"]
    monkeypatch.setattr(support, "_MAGIC", 0x12345678)
    second = opened("HopperPlant")
    second.entries.clear()
    second.set_reals(motor_torque=1.0)
    second.step(0.0)
    values = second.reals(*PLANT_OUTPUTS)
    assert second.entries == Counter(write=1, do_step=1, read=1), "a table with a wrong header was served"
    plant.set_reals(motor_torque=1.0)
    plant.step(0.0)
    assert plant.reals(*PLANT_OUTPUTS) == values


def _instances(fmu_class):
    import gc

    return [o for o in gc.get_objects() if type(o) is fmu_class]
