"""FMUs made elsewhere: every FMI type, termination and no units, against fmpy's own simulate.

The test FMUs are C, written here as another tool would make them (tests/support/c_test_fmus.py).
For each, ``hopper-cosim run --system one.toml`` must give the samples of
``fmpy.simulate_fmu(path, fmi_type="CoSimulation", step_size=h, output_interval=h)`` on every
output both record (fmpy does not record String and Binary outputs; they are checked against
the values the FMU's C code computes).
"""

import csv

import numpy as np
import pytest
from support.c_test_fmus import build_pass_through_fmu, build_types_fmu

from cosim.cli import main
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system

STEP = 0.1
# Start values of every settable type (Binary is set from its start value in the description).
SETS = {"gain": 3.0, "label": "L", "Float64_in": 0.75, "Int32_in": 41, "Boolean_in": False, "Enumeration_in": 3,
        "String_in": 'a,"b"'}
SETS3 = {**SETS, "Float32_in": 0.5, "Int8_in": -5, "UInt8_in": 250, "Int16_in": -1000, "UInt16_in": 60000,
         "UInt32_in": 4000000000, "Int64_in": -(2**50), "UInt64_in": 2**52, "vector_in": [4.0, -5.0, 0.125]}
OURS_ONLY3 = {"Binary_in": "ff0001"}  # hex; fmpy's start_values cannot set a Binary


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("foreign")
    return {2: build_types_fmu(2, folder / "v2"), 3: build_types_fmu(3, folder / "v3"),
            "pass": build_pass_through_fmu(folder / "pass")}


def one_component_system(fmu, folder, stop=1.0):
    path = folder / "one.toml"
    path.write_text(f'[experiment]\nstep = {STEP}\nstop = {stop}\n\n[[components]]\nname = "m"\nfmu = "{fmu}"\n')
    return path


def _set_text(name, value):
    if isinstance(value, list):
        return f"m.{name}=[{','.join(map(repr, value))}]"
    return f"m.{name}={str(value).lower() if isinstance(value, bool) else value}"


def _elements(name, shape):
    """Our column names of an array's elements, in fmpy's (row-major) order."""
    import itertools

    return [f"{name}[{','.join(map(str, index))}]" for index in itertools.product(*(range(1, n + 1) for n in shape))]


@pytest.mark.parametrize("version", [2, 3])
def test_a_one_component_run_gives_fmpys_samples_on_every_output(fmus, version, tmp_path, capsys):
    from fmpy import simulate_fmu

    sets = SETS3 if version == 3 else SETS
    system = one_component_system(fmus[version], tmp_path)
    output = tmp_path / "ours.csv"
    argv = ["run", "--system", str(system), "--output", str(output)]
    for name, value in {**sets, **(OURS_ONLY3 if version == 3 else {})}.items():
        argv += ["--set", _set_text(name, value)]
    assert main(argv) == 0
    with open(output, newline="") as stream:
        rows = list(csv.DictReader(stream))
    theirs = simulate_fmu(str(fmus[version]), fmi_type="CoSimulation", step_size=STEP, output_interval=STEP,
                          stop_time=1.0, start_values=dict(sets))
    assert len(rows) == len(theirs) == 11
    compared = [name for name in theirs.dtype.names if name != "time"]
    assert len(compared) == (16 if version == 3 else 6)  # FMI 3: two of them arrays
    for name in compared:
        values = theirs[name].reshape(len(theirs), -1)  # an array's elements, row-major, as columns
        columns = _elements(name, theirs[name].shape[1:]) if theirs[name].ndim > 1 else [name]
        for index, column in enumerate(columns):
            ours = np.array([float(row[f"m.{column}"]) for row in rows])
            if values.dtype.kind == "f":
                # fmpy sums its steps into the time, we count them (t = n h): the last bit differs.
                assert np.allclose(ours, values[:, index], rtol=1e-15, atol=1e-15), column
            else:
                assert np.array_equal(ours, values[:, index].astype(np.float64)), column
    # Text outputs, which fmpy does not record: as the C code computes them, quoted as CSV says.
    assert [row["m.String_out"] for row in rows[:2]] == ['L/a,"b"#0', 'L/a,"b"#1']
    if version == 3:
        assert {row["m.Binary_out"] for row in rows} == {"0100ff"}  # ff0001 reversed, as hex
        assert rows[-1]["m.UInt64_out"] == str(2**52 + 10) and rows[-1]["m.Int8_out"] == "5"
        assert [rows[-1][f"m.vector_out[{i}]"] for i in (1, 2, 3)] == ["12", "-15", "0.375"]  # gain 3
        assert rows[-1]["m.matrix_out[2,1]"] == "102"  # 10 steps + 2 i + j, row-major


@pytest.mark.parametrize("version", [2, 3])
def test_a_request_to_end_the_simulation_ends_the_run_cleanly(fmus, version, tmp_path, capsys):
    from fmpy import simulate_fmu

    system = one_component_system(fmus[version], tmp_path)
    output = tmp_path / "ended.csv"
    assert main(["run", "--system", str(system), "--set", "m.stop_after=0.5", "--output", str(output)]) == 0
    assert "m asked to end the simulation; the run ends at t = 0.5 s" in capsys.readouterr().err
    text = output.read_text()
    assert not text.startswith("# INCOMPLETE") and not (tmp_path / "ended.incomplete.csv").exists()
    with open(output, newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [float(r["time"]) for r in rows][-1] == 0.5 and len(rows) == 6
    theirs = simulate_fmu(str(fmus[version]), step_size=STEP, output_interval=STEP, stop_time=1.0,
                          start_values={"stop_after": 0.5})
    if version == 2:
        assert theirs["time"][-1] == 0.5  # fmpy stops at fmi2LastSuccessfulTime too
    else:
        # fmpy 0.3.32 samples once more at the end of the step that asked to terminate, though the
        # FMU reported lastSuccessfulTime = 0.5 s and did not advance: a repeat of the 0.5 s values.
        assert theirs["time"][-1] == pytest.approx(0.6) and theirs["steps"][-1] == theirs["steps"][-2] == 5
    spec = prepare_system(None, system_path=system, assignments=["m.stop_after=0.5"])
    result = Master(spec).run()
    assert result.complete and result.metadata["terminated_by"] == {"instance": "m", "time": 0.5}


def test_a_pass_through_fmu_between_controller_and_plant_changes_nothing(fmus, tmp_path, built_fmus):
    from pathlib import Path

    shipped = (Path(__file__).resolve().parents[2] / "cosim" / "system" / "shipped" / "force.toml").read_text()
    direct_line = 'from = "controller.motor_torque"\nto = "plant.motor_torque"'
    assert direct_line in shipped
    through = shipped.replace(direct_line, 'from = "controller.motor_torque"\nto = "relay.u"\n\n[[connections]]\n'
                                           'from = "relay.y"\nto = "plant.motor_torque"')
    through += f'\n[[components]]\nname = "relay"\nfmu = "{fmus["pass"]}"\n'
    (tmp_path / "through.toml").write_text(through)
    build = next(iter(built_fmus.values())).parent
    direct = Master(prepare_system("drop", "force"), build_dir=build).run()
    relayed_master = Master(prepare_system("drop", system_path=tmp_path / "through.toml"), build_dir=build)
    # The relay has direct feedthrough (no units either): the order puts it after the controller.
    assert relayed_master.order.index("relay") > relayed_master.order.index("controller")
    relayed = relayed_master.run()
    assert relayed.metadata["stepping"] == direct.metadata["stepping"] == "compiled"
    for name in direct.columns:
        assert np.array_equal(direct[name], relayed[name]), name
    assert np.array_equal(relayed["relay.y"], direct["controller.motor_torque"])


def two_instances(fmu, folder, connections):
    path = folder / "two.toml"
    text = f'[experiment]\nstep = {STEP}\nstop = 0.5\n'
    for name in ("a", "b"):
        text += f'\n[[components]]\nname = "{name}"\nfmu = "{fmu}"\n'
    for source, target in connections:
        text += f'\n[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
    path.write_text(text)
    return path


def test_arrays_connect_element_by_element_and_integers_only_to_wider_ones(fmus, tmp_path):
    from cosim.errors import ConnectionCheckError

    system = two_instances(fmus[3], tmp_path, [("a.vector_out", "b.vector_in"), ("a.Int8_out", "b.Int64_in"),
                                               ("a.matrix_out[2,2]", "b.Float64_in")])
    with pytest.raises(ConnectionCheckError, match="type Integer does not match Real"):
        Master(prepare_system(None, system_path=system))
    system = two_instances(fmus[3], tmp_path, [("a.vector_out", "b.vector_in"), ("a.Int8_out", "b.Int64_in"),
                                               ("a.matrix_out[2,2]", "b.Int32_in")])
    result = Master(prepare_system(None, system_path=system)).run()
    # Gauss-Seidel, a first: b steps from a's outputs at the end of the same step.
    # b.vector_out = 2 a.vector_out = 2 (2 [1, 2, 3]), element by element.
    assert [result[f"b.vector_out[{i}]"][-1] for i in (1, 2, 3)] == [4.0, 8.0, 12.0]
    # b.Int64_out = its input (a.Int8_out) + its 5 steps; the same through the matrix element.
    assert result["b.Int64_out"][-1] == result["a.Int8_out"][-1] + 5
    assert result["b.Int32_out"][-1] == result["a.matrix_out[2,2]"][-1] + 5
    narrowing = two_instances(fmus[3], tmp_path, [("a.Int64_out", "b.Int8_in"), ("a.UInt8_out", "b.Int8_in")])
    with pytest.raises(ConnectionCheckError) as refused:
        Master(prepare_system(None, system_path=narrowing))
    assert "Int64 values may not fit Int8" in str(refused.value) and "UInt8 values may not fit Int8" in str(refused.value)


def test_an_array_start_value_of_the_wrong_length_is_named(fmus, tmp_path):
    from cosim.errors import SystemDescriptionError

    system = one_component_system(fmus[3], tmp_path)
    with pytest.raises(SystemDescriptionError, match=r"--set m.vector_in=\[1,2\]: vector_in is an array of shape 3 \(3 values\); the value has 2$"):
        Master(prepare_system(None, system_path=system, assignments=["m.vector_in=[1,2]"]))


def test_a_binary_start_value_must_be_hex(fmus, tmp_path):
    from cosim.errors import SystemDescriptionError

    system = one_component_system(fmus[3], tmp_path)
    with pytest.raises(SystemDescriptionError, match=r"Binary_in is Binary; the value does not fit \(give its bytes as hex"):
        Master(prepare_system(None, system_path=system, assignments=["m.Binary_in=xyz"]))


@pytest.fixture(scope="module")
def resetter(tmp_path_factory):
    from support.c_test_fmus import build_resetter_fmu

    return build_resetter_fmu(tmp_path_factory.mktemp("resetter"))


def _resetter_system(fmu, folder, experiment="", component=""):
    path = folder / "r.toml"
    path.write_text(f'[experiment]\nstep = {STEP}\nstop = 1.0\n{experiment}\n\n[[components]]\nname = "r"\nfmu = "{fmu}"\n'
                    f'start = {{ k = 3.0 }}\n{component}\n')
    return path


def test_start_values_are_set_after_setup_experiment_as_fmpy_sets_them(resetter, tmp_path):
    # The FMU resets k to 1 in fmi2SetupExperiment: a start value set before it would be lost.
    from fmpy import simulate_fmu

    from cosim.system.spec import load_system

    ours = Master(load_system(_resetter_system(resetter, tmp_path))).run()
    theirs = simulate_fmu(str(resetter), step_size=STEP, output_interval=STEP, stop_time=1.0, start_values={"k": 3.0},
                          output=["y", "tolerance"])
    assert ours["r.y"][0] == 3.0
    assert np.array_equal(ours["r.y"], theirs["y"]) and np.array_equal(ours.time, theirs["time"])
    assert np.array_equal(ours["r.tolerance"], theirs["tolerance"])  # both passed the default experiment's 1e-6


def test_an_fmi3_fmu_is_given_the_tolerance_and_the_stop_time_at_initialization(tmp_path):
    """FMI 3 has no setupExperiment: fmi3EnterInitializationMode carries both, in process and
    in a process of its own."""
    from support.c_test_fmus import build_resetter_fmu

    from cosim.system.spec import load_system

    fmu = build_resetter_fmu(tmp_path / "r3", version=3)
    for isolate in ("", "isolate = true"):
        for experiment, expected in (("", 1e-6), ("tolerance = 1e-4", 1e-4)):
            result = Master(load_system(_resetter_system(fmu, tmp_path, experiment, isolate))).run()
            assert set(result["r.tolerance"]) == {expected} and set(result["r.stop"]) == {1.0}, (isolate, experiment)
            assert result["r.y"][0] == 3.0 and result["r.y"][-1] == pytest.approx(6.0)


@pytest.mark.parametrize("isolate", ["", "isolate = true"])
def test_the_fmus_default_tolerance_is_passed_unless_the_system_or_the_component_says_otherwise(resetter, tmp_path, isolate):
    """In process and in a process of its own (the tolerance crosses the pipe)."""
    from cosim.system.spec import load_system

    cases = [("", "", 1e-6), ("tolerance = 1e-4", "", 1e-4), ("tolerance = 1e-4", "tolerance = 1e-3", 1e-3)]
    for experiment, component, expected in cases:
        component = f"{component}\n{isolate}"
        result = Master(load_system(_resetter_system(resetter, tmp_path, experiment, component))).run()
        assert set(result["r.tolerance"]) == {expected}, (experiment, component)
        assert result.metadata["tolerances"] == {"r": expected}


def test_tolerance_on_the_command_line_and_through_an_ssp(resetter, tmp_path):
    from cosim.system.spec import load_system
    from cosim.system.ssp import export_ssp, load_ssp

    def ran_with(system) -> set:
        assert main(["run", "--system", str(system), "--tolerance", "2e-5", "--output", str(tmp_path / "r.csv")]) == 0
        with open(tmp_path / "r.csv") as stream:
            return {float(row["r.tolerance"]) for row in csv.DictReader(stream)}

    assert ran_with(_resetter_system(resetter, tmp_path, "tolerance = 1e-4")) == {2e-5}  # over the file's experiment
    assert ran_with(_resetter_system(resetter, tmp_path, component="tolerance = 1e-3")) == {1e-3}  # the component's own wins
    spec = load_system(_resetter_system(resetter, tmp_path, "tolerance = 1e-4", "tolerance = 1e-3"))
    back = load_ssp(export_ssp(spec, tmp_path / "r.ssp"))
    assert back.experiment.tolerance == 1e-4 and back.component("r").tolerance == 1e-3
    assert Master(back).run().metadata["tolerances"] == {"r": 1e-3}
    with pytest.raises(SystemExit) as refused:
        main(["run", "--system", str(tmp_path / "r.toml"), "--tolerance", "0", "--output", str(tmp_path / "x.csv")])
    assert refused.value.code == 2


@pytest.fixture(scope="module")
def mixer(tmp_path_factory):
    from support.c_test_fmus import build_mixer_fmu

    return build_mixer_fmu(tmp_path_factory.mktemp("mixer"))


def _loop_system(fmu, folder, coupling, order=""):
    path = folder / f"loop-{coupling}.toml"
    path.write_text(f'[experiment]\nstep = {STEP}\nstop = 1.0\ncoupling = "{coupling}"\n{order}\n\n'
                    f'[[components]]\nname = "a"\nfmu = "{fmu}"\n\n'
                    f'[[components]]\nname = "b"\nfmu = "{fmu}"\nstart = {{ gain = -0.25 }}\n\n'
                    '[[connections]]\nfrom = "a.y"\nto = "b.u"\n\n[[connections]]\nfrom = "b.y"\nto = "a.u"\n')
    return path


def _fmpy_jacobi_loop(fmu, steps):
    """Two Mixers feeding each other, by hand with fmpy: the start values settled in
    declaration order, then every input from the values at the start of the step."""
    import shutil

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(str(fmu))
    folder = extract(str(fmu))
    units = {name: FMU2Slave(guid=description.guid, unzipDirectory=folder, modelIdentifier="Mixer", instanceName=name)
             for name in ("a", "b")}
    try:
        for name, unit in units.items():
            unit.instantiate()
            unit.setupExperiment(startTime=0.0, stopTime=1.0)
            if name == "b":
                unit.setReal([0], [-0.25])
            unit.enterInitializationMode()
            unit.exitInitializationMode()
        y = {name: unit.getReal([2])[0] for name, unit in units.items()}
        for name, other in (("a", "b"), ("b", "a")):  # settled along the order, each seeing the newest
            units[name].setReal([1], [y[other]])
            y[name] = units[name].getReal([2])[0]
        rows = [(0.0, y["a"], y["b"])]
        for n in range(steps):
            start, end = n * STEP, (n + 1) * STEP if n + 1 < steps else 1.0
            held = dict(y)
            for name, other in (("a", "b"), ("b", "a")):
                units[name].setReal([1], [held[other]])
                units[name].doStep(currentCommunicationPoint=start, communicationStepSize=end - start)
                y[name] = units[name].getReal([2])[0]
            rows.append((end, y["a"], y["b"]))
        return np.array(rows)
    finally:
        for unit in units.values():
            unit.terminate()
            unit.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_jacobi_runs_an_algebraic_loop_as_a_hand_written_fmpy_loop(mixer, tmp_path, compiled):
    from cosim.system.spec import load_system

    ours = Master(load_system(_loop_system(mixer, tmp_path, "jacobi")), compiled=compiled).run()
    theirs = _fmpy_jacobi_loop(mixer, len(ours.time) - 1)
    assert ours.complete and len(ours.time) == 11
    assert np.array_equal(ours.time, theirs[:, 0])
    assert np.array_equal(ours["a.y"], theirs[:, 1]) and np.array_equal(ours["b.y"], theirs[:, 2])


def test_gauss_seidel_refuses_a_loop_naming_it_and_both_ways_out(mixer, tmp_path, capsys):
    from cosim.errors import SystemDescriptionError
    from cosim.system.spec import load_system

    with pytest.raises(SystemDescriptionError) as refused:
        Master(load_system(_loop_system(mixer, tmp_path, "gauss-seidel")))
    said = str(refused.value)
    assert "algebraic loop: a, b feed each other through direct feedthrough" in said
    assert "--coupling jacobi" in said and "--order" in said and "[experiment] order" in said


def test_an_explicit_order_runs_a_loop_in_gauss_seidel_from_a_file_or_the_command_line_for_an_ssp(mixer, tmp_path):
    from cosim.system.spec import load_system
    from cosim.system.ssp import export_ssp

    ordered = Master(load_system(_loop_system(mixer, tmp_path, "gauss-seidel", 'order = ["b", "a"]'))).run()
    assert ordered.complete and ordered.metadata["order"] == ["b", "a"]
    ssp = export_ssp(load_system(_loop_system(mixer, tmp_path, "jacobi")), tmp_path / "loop.ssp")
    assert main(["run", "--system", str(ssp), "--output", str(tmp_path / "j.csv")]) == 0  # the SSP's own coupling: Jacobi
    assert main(["run", "--system", str(ssp), "--coupling", "gauss-seidel", "--order", "b,a", "--output", str(tmp_path / "g.csv")]) == 0
    with open(tmp_path / "g.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [float(row["a.y"]) for row in rows] == list(ordered["a.y"])
    assert main(["run", "--system", str(ssp), "--coupling", "gauss-seidel", "--output", str(tmp_path / "x.csv")]) == 2
    assert main(["run", "--system", str(ssp), "--coupling", "gauss-seidel", "--order", "b,c", "--output", str(tmp_path / "x.csv")]) == 2


def test_a_binary_without_the_optional_state_functions_runs_until_they_are_needed(tmp_path):
    from support.c_test_fmus import build_stateless_fmu

    from cosim.errors import StepFailedError
    from cosim.system.spec import load_system

    fmu = build_stateless_fmu(tmp_path / "stateless")
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstep = {STEP}\nstop = 1.0\n\n[[components]]\nname = "s"\nfmu = "{fmu}"\nstart = {{ u = 2.5 }}\n')
    result = Master(load_system(path)).run()  # no saved states needed: it loads and runs
    assert result.complete and set(result["s.y"]) == {2.5}
    with pytest.raises(StepFailedError) as failed:  # discard retries save every state at each step
        Master(load_system(path), discard_retries=1).run()
    said = str(failed.value)
    assert "s" in said and "Stateless.so does not export fmi2GetFMUstate" in said and "canGetAndSetFMUstate" in said


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_that_finishes_its_step_then_asks_to_end_keeps_that_sample_as_fmpy_does(fmus, version, tmp_path):
    # The Reference-FMUs' Stair class: the step ending at 0.6 s is completed (FMI 2:
    # fmi2LastSuccessfulTime = 0.6 with the Discard; FMI 3: lastSuccessfulTime = 0.6), and fmpy
    # records the sample at 0.6 s.
    from fmpy import simulate_fmu

    starts = {"stop_after": 0.5, "finish_stop": 1.0}
    spec = prepare_system(None, system_path=one_component_system(fmus[version], tmp_path),
                          assignments=[f"m.{k}={v}" for k, v in starts.items()])
    ours = Master(spec).run()
    theirs = simulate_fmu(str(fmus[version]), step_size=STEP, output_interval=STEP, stop_time=1.0, start_values=starts,
                          output=["steps", "clock", "Float64_out", "Int32_out"])
    assert len(ours.time) == len(theirs) == 7 and ours.metadata["terminated_by"] == {"instance": "m", "time": ours.time[-1]}
    assert np.array_equal(ours.time, theirs["time"])
    for name in ("steps", "clock", "Float64_out", "Int32_out"):
        assert np.array_equal(ours[f"m.{name}"], theirs[name].astype(float)), name


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_stair_ends_with_fmpys_last_sample_in_both_passes_with_a_follower(tmp_path, compiled):
    # Alone against fmpy, and with a pass-through after it that must complete the last step too.
    from fmpy import simulate_fmu
    from support.c_test_fmus import build_stair_fmu

    from cosim.system.spec import load_system

    stair = build_stair_fmu(tmp_path / "stair")
    relay = build_pass_through_fmu(tmp_path / "relay")
    path = tmp_path / "stair.toml"
    path.write_text(f'[experiment]\nstep = {STEP}\nstop = 1.0\n\n[[components]]\nname = "s"\nfmu = "{stair}"\n\n'
                    f'[[components]]\nname = "r"\nfmu = "{relay}"\n\n[[connections]]\nfrom = "s.counter"\nto = "r.u"\n')
    master = Master(load_system(path), compiled=compiled)
    ours = master.run()
    assert master.stepping == ("compiled" if compiled else "python")
    theirs = simulate_fmu(str(stair), step_size=STEP, output_interval=STEP, stop_time=1.0, output=["counter"])
    assert len(ours.time) == len(theirs) == 6 and np.array_equal(ours.time, theirs["time"])
    assert np.array_equal(ours["s.counter"], theirs["counter"]) and ours["s.counter"][-1] == 5.0
    assert np.array_equal(ours["r.y"], ours["s.counter"])  # the relay completed the last step too
    assert ours.metadata["terminated_by"] == {"instance": "s", "time": ours.time[-1]}
