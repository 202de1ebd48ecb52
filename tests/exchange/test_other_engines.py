"""Other engines run our exported SSP: ecos (ecospy) and libcosim (libcosimpy).

Both couple Jacobi-style: every component steps from the values of the previous communication
point, and connections are passed on after all have stepped (ecos adds a post-step pass for
direct feedthrough, which changes what a feedthrough output reads afterwards, not what the
plant received during its step). So they are compared with our master in Jacobi mode, on the
plant's outputs, which carry the whole coupled trajectory. With the same step, the same FMUs
and the same start values from the SSP's parameter binding, the trajectories agree to
round-off; the tolerance, 1e-12 m and 1e-10 rad, is two hundred times the largest difference
seen (5e-15 m in ecos, 6e-16 m in libcosim).
"""

import numpy as np
import pytest
from support.ecos import import_ecospy

from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
from cosim.system.ssp import PARAMETER_SET, export_ssp, load_ssp

STEP = 1e-3
STEPS = 1098  # ecos's float clock cannot land on 3T; compare the whole steps both engines take


@pytest.fixture(scope="module")
def exported(built_fmus, tmp_path_factory):
    build = next(iter(built_fmus.values())).parent
    out = tmp_path_factory.mktemp("ssp")
    paths = {}
    for scenario in ("drop", "soft"):
        paths[scenario] = export_ssp(prepare_system(scenario, "force", step_size=STEP), out / f"{scenario}.ssp", build)
    return paths


def ours(path):
    return Master(load_ssp(path).with_experiment(coupling="jacobi")).run()


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_ecos_runs_our_ssp_with_our_numbers(exported, scenario, tmp_path, monkeypatch):
    # ecos unpacks the SSP into $TMPDIR/ecos_ssp_* and leaves it there: keep it in the test's folder.
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    ecospy = import_ecospy()
    rows = []

    class Recorder(ecospy.SimulationListener):
        def post(self, info):
            rows.append((simulation.get_real("plant::body_height"), simulation.get_real("plant::motor_angle")))

    simulation = ecospy.EcosSimulation(step_size=STEP, ssp_path=str(exported[scenario]))
    try:
        simulation.add_listener("recorder", Recorder())
        simulation.init(parameter_set=PARAMETER_SET)
        simulation.step(STEPS)
    finally:
        simulation.terminate()
        simulation.free()
    assert list(tmp_path.glob("ecos_ssp_*")), "ecos unpacked the SSP somewhere else"
    theirs = np.array(rows)
    mine = ours(exported[scenario])
    assert len(theirs) == STEPS
    assert np.abs(mine["plant.body_height"][1:STEPS + 1] - theirs[:, 0]).max() < 1e-12
    assert np.abs(mine["plant.motor_angle"][1:STEPS + 1] - theirs[:, 1]).max() < 1e-10


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_libcosim_runs_our_ssp_with_our_numbers(exported, scenario):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(exported[scenario]), step_size=int(round(STEP * 1e9)))  # integer ns
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    references = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    watched = [references["body_height"], references["motor_angle"]]
    rows = []
    for _ in range(STEPS):
        execution.step()
        rows.append(observer.last_real_values(plant, watched))
    theirs = np.array(rows)
    mine = ours(exported[scenario])
    assert np.abs(mine["plant.body_height"][1:STEPS + 1] - theirs[:, 0]).max() < 1e-12
    assert np.abs(mine["plant.motor_angle"][1:STEPS + 1] - theirs[:, 1]).max() < 1e-10
