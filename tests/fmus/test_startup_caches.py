"""What a run reuses from the runs before it in the same process, and what it must not."""

import os
import shutil
import sys

from cosim.engine.master import Master
from cosim.fmi import FmuComponent, caches
from cosim.fmi.caches import read_description
from cosim.hopper.systems import prepare_system


def test_a_model_description_is_parsed_once_per_fmu_file_version(built_fmus, tmp_path):
    copy = tmp_path / "Ground.fmu"
    shutil.copy2(built_fmus["Ground"], copy)
    first = read_description(copy)
    assert read_description(copy) is first
    shutil.copy2(built_fmus["ForceController"], copy)  # another FMU under the same name
    os.utime(copy, ns=(1, 1))
    assert read_description(copy).modelName == "ForceController"


def test_repeated_runs_do_not_grow_the_import_path(built_fmus):
    build = next(iter(built_fmus.values())).parent
    system = prepare_system("drop", "force", stop_time=0.01)
    Master(system, build_dir=build).run()
    length = len(sys.path)
    for _ in range(3):
        Master(system, build_dir=build).run()
    assert len(sys.path) == length and len(sys.path) == len(set(sys.path))


def test_fmpy_has_what_the_binding_cache_relies_on():
    # fmpy 0.3's private names that cosim/fmi/caches.py uses: a release without them fails here,
    # before a user sees a slower start-up.
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    for slave in (FMU2Slave, FMU3Slave):
        assert callable(getattr(slave, "_loadFunctions", None)), slave
        assert caches.signatures_cached(slave) is not slave


def test_the_cache_takes_fmpys_binding_once_per_class(built_fmus, monkeypatch):
    from fmpy.fmi2 import FMU2Slave

    # A fresh table, as in a new process (an earlier test's would hide how it is filled).
    monkeypatch.setattr(caches, "_FAST_SLAVES", {})
    fast = caches.signatures_cached(FMU2Slave)
    calls = []
    original = FMU2Slave._loadFunctions
    monkeypatch.setattr(FMU2Slave, "_loadFunctions", lambda self: calls.append(1) or original(self))
    for _ in range(3):
        unit = FmuComponent("c", built_fmus["ForceControllerC"])
        unit.instantiate()
        try:
            bound = unit._fmu._functions
            assert type(unit._fmu) is fast and bound["fmi2DoStep"].argtypes is not None
            # fmpy's call logging names each argument from the table too.
            assert bound["fmi2DoStep"].argnames == ["c", "currentCommunicationPoint", "communicationStepSize",
                                                   "noSetFMUStatePriorToCurrentPoint"]
            unit.setup(0.0, 1.0)
            unit.exit_initialization()
            assert unit.do_step(0.0, 1e-3) == 0
        finally:
            unit.free()
    assert issubclass(fast, FMU2Slave) and calls == [1]  # once: the first instance of the process


def test_an_fmpy_without_the_private_binding_still_works(built_fmus, monkeypatch):
    class Plain:
        pass

    assert caches.signatures_cached(Plain) is Plain  # nothing to patch: fmpy's own binding stays


def test_bound_functions_come_from_one_table_and_still_work(built_fmus):
    from fmpy.fmi2 import FMU2Slave

    fast = caches.signatures_cached(FMU2Slave)
    assert caches.signatures_cached(FMU2Slave) is fast and issubclass(fast, FMU2Slave)
    unit = FmuComponent("c", built_fmus["ForceControllerC"])
    unit.instantiate()
    try:
        bound = unit._fmu._functions
        assert "fmi2DoStep" in bound and bound["fmi2DoStep"].argtypes is not None
        unit.setup(0.0, 1.0)
        unit.exit_initialization()
        assert unit.do_step(0.0, 1e-3) == 0
    finally:
        unit.free()


def test_the_per_step_calls_do_not_use_fmpys_table_of_functions(built_fmus):
    # cosim/fmi/binding.py binds get, set and doStep itself: with fmpy's table emptied after
    # instantiation, a controller still reads, writes and steps (FMI 2 and FMI 3).
    from cosim.fmi import Fmu3Component

    for unit in (FmuComponent("c2", built_fmus["ForceControllerC"]), Fmu3Component("c3", built_fmus["ForceControllerC3"])):
        unit.instantiate()
        try:
            unit.setup(0.0, 1.0)
            unit.exit_initialization()
            unit._fmu._functions.clear()
            unit.writer(["spring_deflection"])([0.01])
            assert unit.do_step(0.0, 1e-3) == 0
            assert unit.reader(["motor_torque"])()[0] == unit.reader(["motor_torque"])()[0]
            assert unit.native_calls(["motor_torque"], ["spring_deflection"]) is not None
        finally:
            unit.free()
