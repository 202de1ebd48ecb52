"""Every command that takes --controller offers every controller of the one table."""

from __future__ import annotations

import pytest

from cosim.cli import main
from cosim.system.controllers import CONTROLLERS


@pytest.mark.parametrize("command", ["run", "sweep", "export-ssp", "export-fmu"])
def test_help_lists_every_controller(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in CONTROLLERS) and "force-c3" in text


def test_the_reference_the_dating_and_the_help_read_the_one_controller_table(capsys):
    # The reference's kinds of law, which of them it samples, its --controller help and the
    # FMUs whose measurements are dated all come from cosim.system.controllers.
    from cosim.analysis import cases
    from cosim.hopper import measurements
    from cosim.system.controllers import REFERENCE_LAWS, SAMPLED_LAWS

    assert REFERENCE_LAWS == cases.CONTROLLERS == ("passive", "force", "predictive", "adaptive")
    assert SAMPLED_LAWS == cases.SAMPLED == ("predictive", "adaptive")
    assert set(cases._PARAMETERS) == set(REFERENCE_LAWS) - {"passive"}  # every law with parameters has them
    assert (measurements.PREDICTIVE_FMU, measurements.ADAPTIVE_FMU) == (CONTROLLERS["predictive"].fmu, CONTROLLERS["adaptive"].fmu)
    with pytest.raises(SystemExit):
        main(["reference", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert ("passive (locked motor), force (the thesis law, continuous; default), predictive (the predictive law, sampled "
            "and held every --step-size), adaptive (the adaptive law, sampled and held every --step-size)") in text, text


def _subcommands():
    from cosim.cli.parser import build_parser

    parser = build_parser()
    choices = next(a for a in parser._actions if a.dest == "command").choices
    return parser, choices


def test_every_option_of_every_command_has_help_text():
    parser, commands = _subcommands()
    missing = [f"{name} {action.option_strings or action.dest}" for name, sub in [("hopper-cosim", parser), *commands.items()]
               for action in sub._actions if action.dest != "help" and action.help is None and action.dest != "command"]
    assert missing == []


def test_one_vocabulary_output_names_a_file_out_dir_a_folder():
    _, commands = _subcommands()
    for name, sub in commands.items():
        options = {o for action in sub._actions for o in action.option_strings}
        if "--output" in options:
            assert "--out-dir" not in options, name
        if "--out-dir" in options:
            assert "--out" in options, f"{name}: --out is the alias of --out-dir"
    assert {"reproduce", "sweep", "build"} <= {n for n, s in commands.items() if any("--out-dir" in a.option_strings for a in s._actions)}


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("hopper-cosim ")
