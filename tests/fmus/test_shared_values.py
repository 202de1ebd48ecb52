"""Our loader serves the Python FMUs' gets and sets of inputs and published outputs from C.

Through fmpy's ctypes calls into the built FMUs (FMI 2 and FMI 3): a get or a set the loader
serves must not enter Python, and must give what Python would; a call that may change the
outputs must make the next get of them ask Python again; the FMU state, a reset and a set
mixing inputs with parameters keep the inputs Python and the host see the same. Python's
entries are counted on the FMU's own class (the one the FMU's script defines), before the
instance is made, so what is counted is what pythonfmu and the loader call.
"""

from __future__ import annotations

import ctypes
import shutil
import sys
from collections import Counter

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

from fmus.packaging.python_fmu import script_module
from fmus.packaging.specs import FMUS


class Opened:
    """One instance of a built FMU through fmpy, initialized, with its Python entries counted."""

    def __init__(self, path, name: str, folder=None) -> None:
        self.description = read_model_description(str(path))
        self.folder = str(folder) if folder is not None else extract(str(path))
        self.fmi3 = self.description.fmiVersion.startswith("3")
        kind = FMU3Slave if self.fmi3 else FMU2Slave

        def slave():
            return kind(guid=self.description.guid, unzipDirectory=self.folder, instanceName=name,
                        modelIdentifier=self.description.coSimulation.modelIdentifier)

        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.messages: list[tuple[int, str]] = []  # (status, message) as the host's logger got them
        # A first instance imports the FMU's module, whose class is then counted; it lives as
        # long as the counted one (fmpy's freeInstance also closes the library).
        self.first = slave()
        self.first.instantiate()
        spec = next(s for s in FMUS if s.model_name == name)
        self.fmu_class = getattr(sys.modules[script_module(spec)], name)
        self.entries = Counter()
        self._patched = []
        # The adapter's own doStep (the class after SharedValues), which every step reaches.
        order = self.fmu_class.__mro__
        adapter = order[order.index(sys.modules["hopper_fmu_support"].SharedValues) + 1]
        for owner, method in ((self.fmu_class, "read"), (self.fmu_class, "write"), (self.fmu_class, "_set_fmu_state"),
                              (self.fmu_class, "exit_initialization_mode"), (self.fmu_class, "_loader_refresh"),
                              (adapter, "do_step")):
            original = getattr(owner, method)
            self._patched.append((owner, method, owner.__dict__.get(method)))

            def counted(instance, *arguments, _original=original, _method=method):
                self.entries[_method] += 1
                return _original(instance, *arguments)

            setattr(owner, method, counted)
        others = {id(o) for o in _instances(self.fmu_class)}
        self.slave = slave()
        self._instantiate_logging()  # takes the counted entries
        self.instance = next(o for o in _instances(self.fmu_class) if id(o) not in others)  # its Python object
        if not self.fmi3:
            self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def _instantiate_logging(self) -> None:
        def logged(status: int, message: bytes) -> None:
            self.messages.append((status, message.decode()))

        if self.fmi3:
            self._logger = fmi3LogMessageCallback(lambda environment, status, category, message: logged(status, message))
            self.slave.instantiate(logMessage=self._logger)
        else:
            self._logger = fmi2CallbackLoggerTYPE(lambda environment, name, status, category, message: logged(status, message))
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = self._logger
            self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
            self._callbacks.freeMemory = defaultCallbacks.freeMemory
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)  # pythonfmu logs nothing without

    def raw_step(self, time: float, size: float = 1e-3) -> tuple[int, float, tuple]:
        """doStep through the FMU's own entry point (fmpy raises on a discard): its status, the
        last successful time (fmi2GetRealStatus; FMI 3's argument) and FMI 3's three flags,
        which were 7 before the call."""
        dll, instance = self.slave.dll, ctypes.c_void_p(self.slave.component)

        def entry(name, *argtypes):  # with argument types of ours (fmpy's take no byte pointers)
            return ctypes.CFUNCTYPE(ctypes.c_int, *argtypes)(ctypes.cast(getattr(dll, name), ctypes.c_void_p).value)

        real, pointer, byte = ctypes.c_double, ctypes.c_void_p, ctypes.c_uint8
        last = real(-1.0)
        if self.fmi3:
            flags = [byte(7) for _ in range(3)]
            step = entry("fmi3DoStep", pointer, real, real, byte, *(ctypes.POINTER(byte),) * 3, ctypes.POINTER(real))
            status = step(instance, time, size, 0, *(ctypes.byref(f) for f in flags), ctypes.byref(last))
            return status, last.value, tuple(f.value for f in flags)
        status = entry("fmi2DoStep", pointer, real, real, ctypes.c_int)(instance, time, size, 0)
        query = entry("fmi2GetRealStatus", pointer, ctypes.c_int, ctypes.POINTER(real))
        assert query(instance, 2, ctypes.byref(last)) == 0  # fmi2LastSuccessfulTime
        return status, last.value, ()

    def reals(self, *names):
        get = self.slave.getFloat64 if self.fmi3 else self.slave.getReal
        return list(get([self.vr[n] for n in names]))

    def set_reals(self, **values):
        put = self.slave.setFloat64 if self.fmi3 else self.slave.setReal
        put([self.vr[n] for n in values], list(values.values()))

    def step(self, time: float, size: float = 1e-3):
        self.slave.doStep(time, size)

    def close(self):
        for owner, method, original in reversed(self._patched):
            if original is None:
                delattr(owner, method)
            else:
                setattr(owner, method, original)
        self.slave.terminate()
        self.slave.freeInstance()
        self.first.freeInstance()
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
    instance = plant.instance
    row = dict(zip(instance._row_names, instance._output_row()))
    assert served == [row[n] for n in PLANT_OUTPUTS] + [2.0]
    assert served[0] != 0.2275, "the step did not move the body"


@pytest.mark.parametrize("name", ["Ground", "Ground3"])
def test_a_set_makes_a_feedthrough_fmu_compute_its_outputs_once_more(opened, name):
    ground = opened(name)
    ground.entries.clear()

    def computed() -> int:  # by the loader's direct call, or by pythonfmu's get
        return ground.entries["_loader_refresh"] + ground.entries["read"]

    first = ground.reals("ground_height", "ground_compliance")
    again = ground.reals("ground_height")
    assert computed() == 1, "outputs known since the last get must be served"
    ground.set_reals(toe_height=0.5)
    moved = ground.reals("ground_height", "toe_height")
    assert computed() == 2, "a set of an input must make the next get ask Python"
    assert moved[1] == 0.5 and again == first[:1]
    ground.step(0.0)
    ground.reals("ground_height")
    assert computed() == 3, "a step must make the next get ask Python"
    assert ground.entries["read"] == 0, "the loader's own call did not compute the outputs"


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
    instance = plant.instance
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
    assert controller.entries["_loader_refresh"] == 1
    instance = controller.instance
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
    assert plant.entries["_loader_refresh"] == 0
    plant.set_reals(motor_torque=1.0)
    plant.step(0.0)
    assert plant.reals(*PLANT_OUTPUTS) == values


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_a_refused_step_is_a_discard_whose_message_reaches_the_host(opened, name):
    plant = opened(name)
    plant.entries.clear()
    status, last, flags = plant.raw_step(5.0)  # the plant is at t = 0: refused
    assert (status, last) == (2, 5.0), "a refused step: a discard, its start the last successful time"
    assert plant.messages[-1] == (3, f"{name} at t = 5.0 s: doStep from t = 5.0 s but the plant is at t = 0.0 s")
    status, last, flags = plant.raw_step(0.0)
    assert (status, last) == (0, 0.001)
    assert flags in ((), (7, 7, 7)), "pythonfmu3 leaves the event, terminate and early-return flags as they were"
    assert plant.entries["do_step"] == 2


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3"])
def test_an_exception_in_a_step_is_reported_as_pythonfmu_reports_it(opened, name, monkeypatch):
    plant = opened(name)
    calls = []

    def broken(self, current_time, step_size):
        calls.append(current_time)
        raise RuntimeError("broken on purpose")

    monkeypatch.setattr(sys.modules["hopper_plant_fmu"].HopperPlant, "do_step", broken)
    status, _, _ = plant.raw_step(0.0)
    assert calls == [0.0], "the step was made twice"
    assert status == 4  # fmiFatal, as pythonfmu gives for any exception
    assert "[doStep] PyObject_CallMethod" in plant.messages[-1][1]
    assert "RuntimeError('broken on purpose')" in plant.messages[-1][1]


def _instances(fmu_class):
    import gc

    return [o for o in gc.get_objects() if type(o) is fmu_class]


_RAISE_THEN_FREE = """
import gc, sys
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
description = read_model_description(sys.argv[1])
folder = extract(sys.argv[1])
def slave():
    return FMU2Slave(guid=description.guid, unzipDirectory=folder, instanceName="p",
                     modelIdentifier=description.coSimulation.modelIdentifier)
kept = slave()
kept.instantiate()  # holds the library while the others come and go
fmu_class = sys.modules["hopper_plant_fmi2"].HopperPlant
before = sys.getrefcount(fmu_class)
mass = next(v.valueReference for v in description.modelVariables if v.name == "body_mass")
for round in range(3):
    failing = slave()
    failing.instantiate()
    failing.setupExperiment(startTime=0.0)
    failing.enterInitializationMode()
    failing.setReal([mass], [-1.0])
    try:
        failing.exitInitializationMode()  # the adapter raises: an invalid parameter
    except Exception as error:
        print("refused:", error)
    failing.fmi2FreeInstance(failing.component)  # free the instance, keep the library
    for _ in range(5):
        junk = [[object()] for _ in range(50000)]
        gc.collect()
    # Every reference released was one taken: the class is held at least as before.
    print("references to the FMU class:", before, sys.getrefcount(fmu_class))
    assert sys.getrefcount(fmu_class) >= before, "the FMU's class was released once too often"
print("alive")
"""


def test_a_call_that_raises_leaves_the_process_sound_when_the_instance_is_freed(built_fmus):
    # pythonfmu releases the instance, its class and its log queue once too often after a call
    # that raises; unguarded, the freed class crashed the garbage collector a little later.
    import subprocess

    done = subprocess.run([sys.executable, "-c", _RAISE_THEN_FREE, str(built_fmus["HopperPlant"])], capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("refused:") == 3 and done.stdout.strip().endswith("alive")


@pytest.mark.parametrize("name", ["HopperPlant", "HopperPlant3", "ForceController"])
def test_under_pythonfmus_own_binary_the_fmu_shares_nothing_and_gives_the_same_numbers(built_fmus, name, tmp_path):
    # The FMU with its binary replaced by pythonfmu's library (beside it in pythonfmu/): what a
    # plain pythonfmu FMU of this adapter would be. No offer, no table: every call goes through
    # pythonfmu, and the samples are the ones our loader serves.
    ours = Opened(built_fmus[name], name)
    plain_folder = tmp_path / "plain"
    shutil.copytree(ours.folder, plain_folder)
    platform = "x86_64-linux" if ours.fmi3 else "linux64"
    binaries = plain_folder / "binaries" / platform
    shutil.copy2(binaries / "pythonfmu" / f"{name}.so", binaries / f"{name}.so")
    plain = Opened(built_fmus[name], name, folder=plain_folder)
    try:
        assert ours.instance._table is not None and plain.instance._table is None
        inputs = [v.name for v in ours.description.modelVariables if v.causality == "input" and v.type == "Real"]
        outputs = [v.name for v in ours.description.modelVariables if v.causality == "output" and v.type == "Real"]
        for step in range(300):
            values = {n: 0.002 * ((step * 7 + i) % 11) for i, n in enumerate(inputs)}
            samples = []
            for fmu in (ours, plain):  # a master's order: set, get (feedthrough), step, get
                fmu.set_reals(**values)
                samples.append(fmu.reals(*outputs))
                fmu.step(step * 1e-3)
                samples[-1] += fmu.reals(*outputs)
            assert samples[0] == samples[1], f"step {step}"
    finally:
        plain.close()
        ours.close()
