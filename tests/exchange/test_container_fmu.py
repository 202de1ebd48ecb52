"""The whole hopper as one FMU (``export-fmu``): fmpy, libcosim and the master agree.

The container (fmu-manipulation-toolbox, parallel mode) steps every FMU from the values of the
last communication point, which is our Jacobi coupling. Measured on drop and soft: the body
height agrees to 1.2e-15 m, every output to 5e-12 relative (the container sums its internal
steps into its clock where the master multiplies, so the time each FMU sees differs in the
last bit; the force law's stance window turns that into 1e-12 N). The tolerances, 1e-12 m and
1e-9 relative, leave two orders of magnitude of room.
"""

from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.engine.master import Master
from cosim.hopper.fmu_export import SCENARIO_NUMBERS, export_fmu, whole_step_stop
from cosim.hopper.systems import prepare_system

STEP = 1e-3


def system(scenario):
    return prepare_system(scenario, "force", step_size=STEP, coupling="jacobi")


@pytest.fixture(scope="module")
def containers(built_fmus, tmp_path_factory):
    build = next(iter(built_fmus.values())).parent
    out = tmp_path_factory.mktemp("container")
    return {scenario: export_fmu(system(scenario), out / f"Hopper_{scenario}.fmu", build)[0] for scenario in ("drop", "soft")}


def ours(scenario, build):
    spec = system(scenario)
    return Master(spec.with_experiment(stop=whole_step_stop(spec)), build_dir=build).run()


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_fmpy_runs_the_container_with_our_numbers(containers, built_fmus, scenario):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    path = containers[scenario]
    assert validate_fmu(str(path)) == []
    theirs = simulate_fmu(str(path), output_interval=STEP)  # the container's own default experiment
    mine = ours(scenario, next(iter(built_fmus.values())).parent)
    assert np.array_equal(theirs["time"], mine.time)
    outputs = [n for n in theirs.dtype.names if n != "time"]
    assert {"plant.body_height", "plant.spring_force", "plant.motor_angle", "plant.applied_motor_torque",
            "controller.desired_force", "controller.motor_torque"} <= set(outputs)
    assert set(outputs) == set(mine.columns)  # every output of every component, named as our columns
    assert np.abs(theirs["plant.body_height"] - mine["plant.body_height"]).max() < 1e-12
    for name in outputs:
        expected = mine[name].astype(float)
        assert np.allclose(theirs[name].astype(float), expected, rtol=1e-9, atol=1e-9), name


def test_a_tool_that_sets_numbers_only_can_choose_the_scenario(containers, built_fmus):
    from fmpy import simulate_fmu

    # The soft container, switched to the drop by the Integer parameter alone.
    theirs = simulate_fmu(str(containers["soft"]), output_interval=STEP,
                          start_values={"ground.scenario_number": SCENARIO_NUMBERS["drop"]})
    drop = ours("drop", next(iter(built_fmus.values())).parent)
    assert np.abs(theirs["plant.body_height"] - drop["plant.body_height"]).max() < 1e-12
    assert theirs["ground.ground_height"].min() == pytest.approx(-0.05)


def test_libcosim_runs_the_container_as_one_component(containers, built_fmus):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(round(STEP * 1e9)))  # integer nanoseconds
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(containers["drop"]), instance_name="hopper"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    mine = ours("drop", next(iter(built_fmus.values())).parent)
    rows = []
    for _ in range(len(mine.time) - 1):
        execution.step()
        rows.append(observer.last_real_values(index, [references["plant.body_height"]])[0])
    assert np.abs(np.array(rows) - mine["plant.body_height"][1:]).max() < 1e-12


def test_the_cli_writes_the_container_and_says_how_it_steps(tmp_path, built_fmus, monkeypatch, capsys):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    output = tmp_path / "Hopper.fmu"
    assert main(["export-fmu", "--scenario", "soft", "--output", str(output)]) == 0
    captured = capsys.readouterr()
    assert output.exists() and "plant, ground, controller inside" in captured.out
    assert "steps as the jacobi coupling, not gauss-seidel" in captured.err  # the shipped system's coupling
    assert "its default stop time is 1.098 s" in captured.err
    assert not list(tmp_path.glob(".*.part"))
    # A multi-rate system cannot be a container: refused with the reason, nothing written.
    toml = tmp_path / "slow.toml"
    shipped = Path(__file__).resolve().parents[2] / "cosim" / "system" / "shipped" / "force.toml"
    toml.write_text(shipped.read_text().replace('fmu = "builtin:ForceController"', 'fmu = "builtin:ForceController"\nstep_multiple = 2'))
    assert main(["export-fmu", str(toml), "--output", str(tmp_path / "Slow.fmu")]) == 2
    assert "step_multiple = 2" in capsys.readouterr().err and not (tmp_path / "Slow.fmu").exists()


def test_the_shipped_gauss_seidel_system_in_a_container_is_the_jacobi_run(tmp_path, built_fmus):
    """Said in the note, checked here: the container ignores the system's Gauss-Seidel."""
    from fmpy import simulate_fmu

    build = next(iter(built_fmus.values())).parent
    spec = prepare_system("soft", "force", step_size=STEP)
    path, notes = export_fmu(spec, tmp_path / "GS.fmu", build)
    assert any("jacobi" in note for note in notes)
    theirs = simulate_fmu(str(path), output_interval=STEP)
    assert np.abs(theirs["plant.body_height"] - ours("soft", build)["plant.body_height"]).max() < 1e-12


def test_the_container_documents_its_fixed_step_and_fmpy_holds_its_outputs_at_a_finer_one(containers):
    import zipfile

    from fmpy import read_model_description, simulate_fmu

    path = containers["soft"]
    assert float(read_model_description(str(path)).defaultExperiment.stepSize) == STEP
    page = zipfile.ZipFile(path).read("documentation/index.html").decode()
    assert f"Its step is fixed: {STEP!r} s" in page and "every other sample repeats" in page
    # What the page says fmpy then does: at half the step every other sample repeats.
    finer = simulate_fmu(str(path), output_interval=STEP / 2, stop_time=20 * STEP, output=["plant.body_height"])
    heights = finer["plant.body_height"]
    pairs = len(heights) // 2
    assert np.array_equal(heights[0:2 * pairs:2], heights[1:2 * pairs:2])  # held over the half step the container did not take
    assert np.all(heights[1:2 * pairs - 1:2] != heights[2:2 * pairs:2])  # and a new value at each whole step


def test_the_fmi3_set_exports_as_an_fmi3_container_with_the_fmi2_containers_samples(containers, built_fmus, tmp_path):
    # An FMI 2 container cannot expose the Booleans of FMI 3 parts; an FMI 3 one carries every
    # output, and fmpy steps it to the FMI 2 container's numbers, bit for bit.
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    build = next(iter(built_fmus.values())).parent
    spec = prepare_system("soft", "force", step_size=STEP, coupling="jacobi", fmi_version="3")
    path, _ = export_fmu(spec, tmp_path / "Hopper3.fmu", build)
    assert read_model_description(str(path)).fmiVersion == "3.0" and validate_fmu(str(path)) == []
    three, two = simulate_fmu(str(path), output_interval=STEP), simulate_fmu(str(containers["soft"]), output_interval=STEP)
    assert set(three.dtype.names) == set(two.dtype.names) and {"plant.in_contact", "plant.spring_bottomed"} <= set(two.dtype.names)
    for name in two.dtype.names:
        assert np.array_equal(three[name], two[name]), name
