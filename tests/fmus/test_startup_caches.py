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
