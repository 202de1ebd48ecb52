"""One test per row of the table in docs/bad-input.md, "Bad input and what you see".

Each row: what the user gives, the exit code, and a fragment of the one-line message.
"""

import math
import zipfile

import pytest

from cosim.cli import main

FORCE_TOML = """
[experiment]
step = 1e-3
stop = 0.05
{experiment}

[[components]]
name = "plant"
fmu = "builtin:HopperPlant"

[[components]]
name = "controller"
fmu = "builtin:ForceController"
{extra}
"""


@pytest.fixture(autouse=True)
def build_dir(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def system_file(tmp_path, experiment="", extra=""):
    system_file.count = getattr(system_file, "count", 0) + 1
    path = tmp_path / f"system{system_file.count}.toml"
    path.write_text(FORCE_TOML.format(experiment=experiment, extra=extra))
    return str(path)


CONNECT = """
[[connections]]
from = "{a}"
to = "{b}"
"""


def built_controller(tmp_path):
    import os
    from pathlib import Path

    return Path(os.environ["HOPPER_COSIM_BUILD_DIR"]) / "ForceController.fmu"


def rows(tmp_path):
    not_zip = tmp_path / "notes.fmu"
    not_zip.write_text("hello")
    slip = tmp_path / "slip.fmu"
    with zipfile.ZipFile(slip, "w") as archive:
        archive.writestr("../../evil", "x")
        archive.writestr("modelDescription.xml", "<x/>")
    no_binary = tmp_path / "NoBinary.fmu"
    with zipfile.ZipFile(built_controller(tmp_path)) as source, zipfile.ZipFile(no_binary, "w") as archive:
        for entry in source.infolist():
            if not entry.filename.startswith("binaries/linux64/"):
                archive.writestr(entry, source.read(entry))
    return {
        "no binary for this platform": (["run", "drop", "--fmu", f"controller={no_binary}"], 2,
                                        "controller: Cannot find shared library"),
        "unknown scenario": (["run", "dorp"], 2, "unknown scenario 'dorp' (did you mean 'drop'?)"),
        "unknown controller": (["run", "drop", "--controller", "forse"], 2, "did you mean 'force'?"),
        "unknown instance": (["run", "drop", "--set", "plnt.body_mass=12"], 2, "unknown instance 'plnt' (did you mean 'plant'?)"),
        "sensor errors without the Sensors FMU": (["run", "drop", "--set", "sensors.spring_deflection_noise=5e-5"], 2,
                                                  "this run has no Sensors FMU; add --sensors to put it before the controller"),
        "unknown variable": (["run", "drop", "--set", "plant.body_mas=12"], 2,
                             "error: --set plant.body_mas=12: plant has no variable 'body_mas' (did you mean 'body_mass'?)"),
        "unknown scenario value": (["run", "drop", "--set", "ground.scenario=dorp"], 2,
                                   "error: --set ground.scenario=dorp: unknown scenario 'dorp' (did you mean 'drop'?)"),
        "wrong type": (["run", "drop", "--set", "ground.scenario=3"], 2, "scenario is String; the value does not fit"),
        "not finite": (["run", "drop", "--set", "plant.body_mass=nan"], 2, "value 'nan' is not finite"),
        "infinite, named": (["run", "drop", "--set", "plant.gear_ratio=inf"], 2, "plant.gear_ratio: value 'inf' is not finite"),
        "step longer than a hop": (["run", "drop", "--step-size", "5"], 2,
                                   "--step-size 5: a communication step of 5 s is longer than a whole hop (the nominal period is 0.3663 s)"),
        "malformed --set": (["run", "drop", "--set", "body_mass"], 2, "expected instance.variable=VALUE"),
        "out of physical range": (["run", "drop", "--set", "plant.body_mass=-1"], 2, "body_mass must be > 0, got -1.0"),
        "non-positive step": (["run", "drop", "--step-size", "0"], 2, "must be a finite number > 0"),
        "unknown FMI version": (["run", "drop", "--fmi-version", "4"], 2, "argument --fmi-version: invalid choice: '4' (choose from '2', '3')"),
        "stop before start": (["run", "--system", system_file(tmp_path, "start = 1.0")], 2, "must be after start = 1.0"),
        "TOML syntax": (["run", "--system", system_file(tmp_path, "coupling = gauss")], 2, "not valid TOML"),
        "unknown key": (["run", "--system", system_file(tmp_path, "stpe = 1")], 2, "unknown key 'stpe'"),
        "unknown coupling": (["run", "--system", system_file(tmp_path, 'coupling = "gauss-seidl"')], 2,
                             "[experiment] coupling = 'gauss-seidl': must be one of gauss-seidel, jacobi, iterative (did you mean 'gauss-seidel'?)"),
        "wrong causality": (["run", "--system", system_file(tmp_path, extra=CONNECT.format(a="plant.motor_torque", b="controller.motor_angle"))],
                            2, "plant.motor_torque is an input, a connection goes from an output"),
        "type mismatch": (["run", "--system", system_file(tmp_path, extra=CONNECT.format(a="plant.in_contact", b="controller.motor_angle"))],
                          2, "type Boolean does not match Real"),
        "two sources": (["run", "--system", system_file(tmp_path, extra=CONNECT.format(a="plant.motor_angle", b="controller.motor_angle")
                                                        + CONNECT.format(a="plant.body_height", b="controller.motor_angle"))],
                        2, "already has a source"),
        "unit mismatch": (["run", "--system", system_file(tmp_path, extra=CONNECT.format(a="plant.spring_force", b="controller.motor_angle"))],
                          2, "unit N does not match rad"),
        "missing FMU": (["run", "drop", "--fmu", f"controller={tmp_path / 'nothere.fmu'}"], 2,
                        f"error: --fmu controller={tmp_path / 'nothere.fmu'}: {tmp_path / 'nothere.fmu'}: no such FMU file"),
        "not an FMU": (["run", "drop", "--fmu", f"controller={not_zip}"], 2, "not a valid zip archive"),
        "unsafe archive": (["run", "drop", "--fmu", f"controller={slip}"], 2, "would land outside the extraction folder"),
        "unknown component for --fmu": (["run", "drop", "--fmu", "controler=x.fmu"], 2, "no component 'controler'"),
    }


@pytest.mark.parametrize("row", [
    "unknown scenario", "unknown controller", "unknown instance", "sensor errors without the Sensors FMU", "unknown variable", "unknown scenario value", "wrong type",
    "not finite", "infinite, named", "step longer than a hop",
    "malformed --set", "out of physical range", "non-positive step", "unknown FMI version", "stop before start", "TOML syntax", "unknown key", "unknown coupling",
    "wrong causality", "type mismatch", "two sources", "unit mismatch", "missing FMU", "not an FMU", "unsafe archive",
    "unknown component for --fmu", "no binary for this platform",
])
def test_bad_input_row(tmp_path, capsys, row):
    argv, code, fragment = rows(tmp_path)[row]
    output = tmp_path / "out.csv"
    argparse_refuses = argv[-2:] in (["--step-size", "0"], ["--fmi-version", "4"])  # exits from the parser
    with pytest.raises(SystemExit) if argparse_refuses else _no_exit() as caught:
        returned = main([*argv, "--output", str(output)])
    exit_code = caught.value.code if caught is not None and hasattr(caught, "value") else returned
    err = capsys.readouterr().err
    assert exit_code == code, err
    assert fragment in err, err
    assert "Traceback" not in err
    assert not output.exists()


class _no_exit:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("argv, fragment", [
    (["reproduce", "--out-dir", "/proc/nope"], "--out-dir '/proc/nope': cannot make the folder '/proc/nope'"),
    (["sweep", "drop", "--step-sizes", "2e-3", "1e-3", "--out", "/proc/nope/sens"], "--out-dir '/proc/nope/sens': cannot make"),
    (["run", "drop", "--output", "/proc/nope/x.csv"], "--output '/proc/nope/x.csv': the folder '/proc/nope' does not exist"),
    (["validate", "nope.fmu"], "nope.fmu: no such file"),
    (["host-check", "nope.fmu"], "nope.fmu: no such file"),
])
def test_outputs_and_inputs_that_cannot_be_used_are_bad_input(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_unconnected_input_is_a_warning_not_an_error(tmp_path, capsys):
    output = tmp_path / "out.csv"
    assert main(["run", "--system", system_file(tmp_path), "--output", str(output)]) == 0
    err = capsys.readouterr().err
    assert "input plant.motor_torque is not connected" in err
    assert err.count("input plant.motor_torque is not connected") == 1  # once, not again at the end of the run
    assert output.exists()


@pytest.mark.parametrize("controller", ["passive", "force", "force-c", "force-c3"])
def test_the_shipped_systems_give_no_warning(controller, capsys, tmp_path):
    assert main(["run", "drop", "--controller", controller, "--stop-time", "0.05", "--output", str(tmp_path / "o.csv")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_failing_simulation_exits_1_and_keeps_an_incomplete_file(tmp_path, capsys, misbehaving_fmu):
    system = tmp_path / "failing.toml"
    system.write_text(f"""
[experiment]
step = 0.1
stop = 1.0

[[components]]
name = "bad"
fmu = "{misbehaving_fmu}"
start = {{ behaviour = 2, fail_time = 0.5 }}
""")
    output = tmp_path / "out.csv"
    assert main(["run", "--system", str(system), "--output", str(output)]) == 1
    err = capsys.readouterr().err
    assert "bad: doStep failed at t = 0.5 s" in err and "deliberate failure" in err
    assert not output.exists()
    partial = tmp_path / "out.incomplete.csv"
    lines = partial.read_text().splitlines()
    assert lines[0].startswith("# INCOMPLETE") and lines[1] == "time,bad.y"
    assert lines[-1].startswith("0.5,")


def test_parameter_refused_by_the_ground_fmu_is_bad_input(tmp_path, capsys):
    output = tmp_path / "out.csv"
    assert main(["run", "soft", "--set", "ground.soft_compliance=-1", "--output", str(output)]) == 2
    err = capsys.readouterr().err
    assert "ground refused its start values" in err and "compliance" in err


def test_python_api_arguments_are_checked():
    from cosim.engine.master import Master
    from cosim.errors import SystemDescriptionError
    from cosim.hopper.systems import prepare_system
    from plant import HopperPlant, PlantParameters

    with pytest.raises(SystemDescriptionError, match="step_timeout"):
        Master(prepare_system("drop"), step_timeout=-1.0)
    with pytest.raises(SystemDescriptionError, match="discard_retries"):
        Master(prepare_system("drop"), discard_retries=-1)
    with pytest.raises(ValueError, match="motor_torque must be finite"):
        HopperPlant(PlantParameters()).step(1e-3, math.nan, 0.0, 0.0)


def test_a_negative_number_is_the_options_value_and_its_check_answers(capsys):
    with pytest.raises(SystemExit) as refused:
        main(["run", "drop", "--step-size", "-1e-3", "--output", "x.csv"])
    assert refused.value.code == 2
    assert "argument --step-size: must be a finite number > 0, got '-1e-3'" in capsys.readouterr().err


@pytest.mark.parametrize("option", ["--step-control", "--step-max-multiple", "--tolerance", "--hops"])
def test_every_number_option_answers_a_negative_value_with_its_own_check(option, capsys):
    # The options that take a number are read from the parser: none is left to argparse's
    # "expected one argument" (--step-control was, from a list kept by hand).
    with pytest.raises(SystemExit) as refused:
        main(["run", "drop", option, "-1e-3" if option in ("--step-control", "--tolerance") else "-2", "--output", "x.csv"])
    assert refused.value.code == 2
    said = capsys.readouterr().err
    assert f"argument {option}: must be" in said and "expected one argument" not in said, said


def test_a_mistyped_option_gets_its_commands_usage_and_the_nearest_name(capsys):
    with pytest.raises(SystemExit) as refused:
        main(["run", "drop", "--stop-tme", "1", "--output", "x.csv"])
    assert refused.value.code == 2
    said = capsys.readouterr().err
    assert "hopper-cosim run: error: unrecognized arguments: --stop-tme 1 (did you mean '--stop-time'?)" in said, said
    assert "usage: hopper-cosim run " in said
    with pytest.raises(SystemExit):
        main(["sweep", "--step-sizes", "1e-3", "--out-dir", "sweep-out", "--proceses=2"])
    assert "hopper-cosim sweep: error: unrecognized arguments: --proceses=2 (did you mean '--processes'?)" in capsys.readouterr().err


def test_global_options_may_follow_the_command():
    from cosim.cli.common import BadInput
    from cosim.errors import SystemDescriptionError

    with pytest.raises((BadInput, SystemDescriptionError), match="unknown scenario 'dorp'"):  # --debug: raised, not exit 2
        main(["run", "dorp", "--debug", "--output", "x.csv"])


def test_a_folder_where_an_fmu_file_belongs_is_named_as_a_folder(built_fmus, tmp_path, capsys):
    folder = next(iter(built_fmus.values())).parent
    assert main(["run", "drop", "--fmu", f"controller={folder}", "--output", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert f"{folder}: a folder, not an FMU file; give one .fmu file (it holds " in err and "no such" not in err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["validate", str(empty)]) == 2
    assert f"{empty}: a folder with no .fmu file in it" in capsys.readouterr().err


def test_validate_takes_a_folder_as_every_fmu_in_it(built_fmus, capsys):
    folder = next(iter(built_fmus.values())).parent
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert all(f"{name}.fmu: no problems" in out for name in built_fmus)


def test_an_fmu_given_as_the_system_says_where_it_goes(built_fmus, tmp_path, capsys):
    fmu = built_fmus["ForceController"]
    assert main(["run", "--system", str(fmu), "--output", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "a system is a .toml or .ssp file; an FMU goes to --fmu INSTANCE=" in err and "not valid TOML" not in err


def test_a_file_in_the_way_of_an_output_folder_is_named(tmp_path, capsys):
    in_the_way = tmp_path / "afile"
    in_the_way.write_text("mine")
    assert main(["reproduce", "--out-dir", str(in_the_way)]) == 2
    assert f"the file '{in_the_way}' is in the way (a folder of that name is needed)" in capsys.readouterr().err
    assert in_the_way.read_text() == "mine"


def test_a_bottoming_spring_is_reported_with_the_values_that_made_it(tmp_path, capsys):
    # With 0.3 s steps the deflection at the sample is back to 0; the peak force inside the
    # step says how far the spring went: past k * l_s = 1000 N.
    import re

    assert main(["run", "drop", "--step-size", "0.3", "--output", str(tmp_path / "b.csv")]) == 0
    err = capsys.readouterr().err
    said = re.search(r"the leg spring bottomed out \(compression reached its rest length\) in the step ending at "
                     r"t = 0\.6 s \(plant\.stance_peak_force = ([0-9.]+)\)", err)
    assert said and float(said.group(1)) > 1000.0, err


def test_the_default_stop_is_three_hops_after_a_systems_own_start(tmp_path):
    from controller import ForceControllerParameters
    from cosim.hopper.systems import prepare_system

    period = ForceControllerParameters().nominal().period
    path = tmp_path / "late.toml"
    path.write_text(FORCE_TOML.format(experiment="start = 1.0", extra="").replace("stop = 0.05\n", ""))
    assert prepare_system(None, system_path=path).experiment.stop == 1.0 + 3.0 * period


def test_a_ground_raised_above_the_toe_at_the_apex_is_refused(tmp_path, capsys):
    assert main(["run", "drop", "--set", "ground.drop_depth=-1", "--output", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "--set ground.drop_depth=-1: raises the ground 1 m, to or above the toe at the apex (0.0775 m up)" in err
    assert main(["run", "drop", "--set", "ground.drop_depth=-0.05", "--stop-time", "0.05", "--output", str(tmp_path / "y.csv")]) == 0


@pytest.mark.parametrize("command", [["run", "drop"], ["reference", "drop"], ["export-ssp"]])
def test_a_missing_folder_of_an_output_file_is_named_and_not_made(command, tmp_path, capsys):
    target = tmp_path / "nonexistent" / "dir" / ("x.ssp" if command == ["export-ssp"] else "x.csv")
    assert main([*command, "--output", str(target)]) == 2
    assert f"the folder '{target.parent}' does not exist (make it first; only --out-dir folders are made)" in capsys.readouterr().err
    assert not (tmp_path / "nonexistent").exists()


def test_a_swapped_fmu_without_the_files_start_values_is_named_as_typed(built_fmus, tmp_path, capsys):
    # The ground's FMU given as the plant: the shipped file's start values for the plant are
    # missing from it. One line, in the words typed, not the installed file's path per value.
    typed = f"plant={built_fmus['Ground']}"
    assert main(["run", "drop", "--fmu", typed, "--output", str(tmp_path / "x.csv")]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"hopper-cosim: error: --fmu {typed}: the FMU has no variable of 1 name(s) the system "
                               "(force.toml) gives plant a start value: motor_locked; is it the FMU of plant?")
    assert "site-packages" not in lines[0] and "shipped/force.toml" not in lines[0]


def test_strict_makes_a_physically_invalid_run_exit_3_and_the_result_keeps_its_warnings(tmp_path, capsys):
    from cosim.result import load_result

    # Without --strict the run is a success that warns; with it, exit 3 and the result still written.
    assert main(["run", "drop", "--step-size", "0.3", "--output", str(tmp_path / "plain.npz")]) == 0
    capsys.readouterr()
    assert main(["run", "drop", "--step-size", "0.3", "--strict", "--output", str(tmp_path / "strict.npz")]) == 3
    err = capsys.readouterr().err
    assert "the leg spring bottomed out" in err and "warning(s) under --strict; exit code 3" in err
    for name in ("plain.npz", "strict.npz"):
        assert any("the leg spring bottomed out" in w for w in load_result(tmp_path / name).metadata["warnings"])
    assert main(["run", "drop", "--step-size", "0.3", "--output", str(tmp_path / "b.mat")]) == 0
    assert any("bottomed" in w for w in load_result(tmp_path / "b.mat").metadata["warnings"])
    # A run without a warning is a success under --strict too.
    assert main(["run", "drop", "--strict", "--output", str(tmp_path / "good.npz")]) == 0
    assert "warnings" not in load_result(tmp_path / "good.npz").metadata


def test_a_resume_without_a_journal_and_a_sweep_of_one_step_say_so_and_make_no_folder(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "soft", "--step-sizes", "2e-3", "1e-3", "--resume", "--out-dir", str(out)]) == 2
    assert (f"--resume: no journal of an interrupted sweep in --out-dir {out}, so nothing to finish; run the sweep without "
            "--resume to start it") in capsys.readouterr().err
    assert main(["sweep", "soft", "--step-sizes", "1e-3", "--out-dir", str(out)]) == 2
    assert ("sweep soft: --step-sizes 0.001 and no --grid or --terrain-seeds: nothing to sweep; a step-size study needs two "
            "steps or more (for one run, hopper-cosim run soft --step-size H)") in capsys.readouterr().err
    assert main(["sweep", "soft", "--out-dir", str(out)]) == 2
    assert "sweep soft: no --step-sizes and no --grid or --terrain-seeds: nothing to sweep" in capsys.readouterr().err
    assert not out.exists()
