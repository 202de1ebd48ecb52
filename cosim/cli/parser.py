"""The argument parser of ``hopper-cosim``: every command, its options and their help."""

from __future__ import annotations

import argparse
from pathlib import Path

from cosim.cli import fmu_commands, robustness_commands, run_commands, study_commands
from cosim.cli.common import add_fmi_version_option, add_system_options, non_negative_int, positive_float, positive_int
from cosim.engine.coupling import COUPLING_NAMES
from cosim.system.controllers import controller_help, reference_help

__all__ = ["build_parser"]

# One vocabulary: --output names a file, --out-dir a folder (--out is kept as its alias).
_FILE_HELP = "file to write"
_FOLDER_HELP = "folder to write into (alias: --out)"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("hopper-cosim")
    except PackageNotFoundError:  # run from a checkout that is not installed
        return "(not installed)"


class _VersionAction(argparse.Action):
    """``--version``, looked up only when asked for: importlib.metadata costs some 15 ms at
    every start of the command otherwise."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")  # on stdout, as argparse's own version action
        parser.exit()


def _add_output_file(parser: argparse.ArgumentParser, kind: str) -> None:
    parser.add_argument("--output", required=True, metavar="FILE", help=f"{kind} {_FILE_HELP}")


def _add_output_folder(parser: argparse.ArgumentParser, default: str | None, what: str) -> None:
    suffix = f"; default: ./{default}" if default else ""
    parser.add_argument("--out-dir", "--out", dest="out", metavar="DIR", required=default is None, default=default,
                        help=f"{_FOLDER_HELP}: {what}{suffix}")


_SELF_CONTAINED_HELP = ("each Python FMU carries the CPython it runs on (its shared library, the standard-library modules "
                        "it imports, numpy for the ground), so that a Linux x86_64 host needs no Python at all; some 10 MB "
                        "each, 27 MB the ground")


def _add_export(commands, name: str, summary: str, kind: str, run) -> None:
    """An export command: a system (file or shipped), the system options, one output file."""
    export = commands.add_parser(name, help=summary)
    export.add_argument("system", nargs="?", help="system file (TOML or SSP); default: the shipped one of --controller")
    export.add_argument("--system", dest="system_option", metavar="FILE", help="the same, as run and the studies name it")
    export.add_argument("--scenario", help="sets ground.scenario (undisturbed, drop, soft, random)")
    export.add_argument("--controller", default="force", help=controller_help() + " (when no system file is given)")
    export.add_argument("--self-contained", action="store_true", help=_SELF_CONTAINED_HELP.replace("each Python FMU", "each of our Python FMUs it packs"))
    add_system_options(export)
    _add_output_file(export, kind)
    export.set_defaults(run=run)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hopper-cosim",
        description="FMI co-simulation of a force-controlled series-elastic hopper (Koepl 2009): build the FMUs, "
                    "run scenarios, sweep step sizes and parameters, reproduce the thesis.",
        epilog="Exit codes: 0 success, 1 a simulation failed, 2 bad input, 3 a run finished with warnings "
               "(run --strict), 130 interrupted.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--version", action=_VersionAction, help="show the version and exit")
    commands = parser.add_subparsers(dest="command", required=True)
    # --debug after the command too (``run drop --debug``); SUPPRESS keeps one given before it.
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    add_parser = commands.add_parser
    parser.command_parsers = {}  # each command's parser, by name: for the errors of its options (cosim.cli.main)

    def add_command(name: str, **options) -> argparse.ArgumentParser:
        command = add_parser(name, parents=[debug, *options.pop("parents", [])], **options)
        parser.command_parsers[name] = command
        return command

    commands.add_parser = add_command

    _add_run_commands(commands)
    _add_study_commands(commands)
    _add_reproduction_commands(commands)
    _add_fmu_commands(commands)
    return parser


def _add_run_commands(commands) -> None:
    """``reference``, ``run`` and the two exports."""
    reference = commands.add_parser("reference", help="monolithic reference run (one stiff ODE) to CSV")
    reference.add_argument("scenario", help="undisturbed, drop or soft")
    reference.add_argument("--controller", default="force", help=reference_help())
    reference.add_argument("--step-size", type=positive_float, default=1e-3,
                           help="sample-and-hold period of the sampled laws [s] (default 1e-3)")
    reference.add_argument("--stop-time", type=positive_float, help="end time [s] (default: 3 nominal periods)")
    reference.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="override a parameter (repeatable)")
    _add_output_file(reference, "result (.csv, .npz or .mat, by extension)")
    reference.set_defaults(run=run_commands.reference_command)

    run = commands.add_parser("run", help="co-simulate a scenario through the FMUs, to CSV")
    run.add_argument("scenario", nargs="?", help="undisturbed, drop, soft or random (sets ground.scenario)")
    run.add_argument("--controller", default="force", help=controller_help())
    run.add_argument("--system", help="a system file (TOML) or an SSP 1.0 archive instead of the shipped system; in a "
                                       "TOML file a component may be recorded signals, fmu = \"data:FILE\" (.csv, .npz "
                                       "or .mat, such as a run's --output), replayed as its outputs")
    add_system_options(run)
    run.add_argument("--step-timeout", type=positive_float, help="per-step time limit of a component [s]")
    run.add_argument("--discard-retries", type=non_negative_int, default=0,
                     help="on fmi2Discard, retry the step as 2, 4, ... sub-steps, up to N halvings")
    run.add_argument("--stop-on-warning", action="store_true", help="stop when an FMU returns fmi2Warning")
    run.add_argument("--strict", action="store_true",
                     help="exit 3 when the run finishes with a warning (a physically invalid state: bottomed spring, "
                          "actuator out of travel, body below the ground; or an FMU's fmi2Warning); the result is "
                          "written either way")
    run.add_argument("--error-estimate", action="store_true",
                     help="also carry the solution at half the step and write the estimated coupling error of every Real "
                          "output as a column INST.VAR:error (the run's own columns do not change)")
    run.add_argument("--step-control", type=positive_float, metavar="TOL",
                     help="adapt the macro step to this tolerance on the coupling error (relative to 1 + |value|), "
                          "between --step-size and --step-max-multiple times it")
    run.add_argument("--step-max-multiple", type=positive_int, default=64, metavar="N",
                     help="the longest macro step under --step-control, in steps (a power of two; default 64)")
    run.add_argument("--output-interval", type=positive_float, metavar="SECONDS",
                     help="write every sample this far apart (a whole number of steps) and the last one, instead of "
                          "every step; the run and its checks still see every step (run only: the studies write their "
                          "runs' metrics, not their samples)")
    run.add_argument("--force", action="store_true",
                     help="write a result past 1 GB (without it such a run is refused before it starts); as on the "
                          "other commands, --force goes ahead where the command would refuse")
    _add_output_file(run, "result (.csv, .npz or .mat, by extension; the first two written as the run goes)")
    run.set_defaults(run=run_commands.run_command)

    _add_export(commands, "export-ssp", "write a system (with its FMUs) as an SSP 1.0 archive", "SSP",
                fmu_commands.export_ssp_command)
    _add_export(commands, "export-fmu", "write a system as one co-simulation FMU (a container), for tools that "
                "import a single FMU", "FMU", fmu_commands.export_fmu_command)


def _add_study_commands(commands) -> None:
    """``sweep``, ``robustness`` and ``robustness-targets``."""
    sweep = commands.add_parser("sweep", help="step-size sensitivity, or a grid of parameters and terrains")
    sweep.add_argument("scenario", nargs="?", help="undisturbed, drop, soft or random (sets ground.scenario; a --system keeps its own without it)")
    sweep.add_argument("--controller", default="force", help=controller_help())
    sweep.add_argument("--system", help="a system file (TOML) or an SSP 1.0 archive, ours or another tool's, instead of the "
                                         "shipped system: its step-size study takes the system at a finer step as its reference")
    sweep.add_argument("--fmu", action="append", metavar="INST=PATH",
                       help="swap a component's FMU, e.g. your controller (repeatable); a step-size study then takes the "
                            "system at a finer step as its reference (ours runs our controllers only)")
    sweep.add_argument("--outputs", nargs="+", metavar="INST.VAR",
                       help="the outputs a step-size study of a --system or --fmu judges (default: the hopper's "
                            "plant.body_height and plant.spring_force, else every Real output)")
    sweep.add_argument("--step-sizes", type=positive_float, nargs="+", metavar="H",
                       help="communication steps [s]; two or more alone make a sensitivity study")
    sweep.add_argument("--coupling", choices=COUPLING_NAMES, help="coupling scheme (default gauss-seidel, or a --system's own)")
    sweep.add_argument("--grid", action="append", metavar="INST.VAR=V1,V2,...", help="a swept parameter (repeatable)")
    sweep.add_argument("--terrain-seeds", metavar="FIRST..LAST", help="random terrains with these seeds (scenario random)")
    sweep.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value for every run")
    sweep.add_argument("--sensors", action="store_true", help="with the Sensors FMU between plant and controller (set its errors with --set)")
    add_fmi_version_option(sweep)
    sweep.add_argument("--processes", type=non_negative_int, help="local worker processes (default: 2, or $HOPPER_COSIM_PROCESSES)")
    sweep.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    sweep.add_argument("--force", action="store_true", help="replace the results of an earlier sweep in --out-dir")
    sweep.add_argument("--retries", type=non_negative_int, default=1,
                       help="times a run whose worker process died (a crashing FMU, a kill) runs again on a fresh one "
                            "before it is a failed row (default 1; on Dask the scheduler's allowed-failures decides)")
    sweep.add_argument("--resume", action="store_true",
                       help="finish an interrupted sweep in --out-dir from its journal: only the missing runs (same arguments)")
    _add_output_folder(sweep, None, "sensitivity.csv/.png or sweep.csv/.png")
    sweep.set_defaults(run=study_commands.sweep_command)

    robust = commands.add_parser("robustness", help="controllers over an uncertainty box of plant parameters and sensor errors")
    robust.add_argument("--controller", action="append", help=controller_help(None) + " (repeatable; default force and predictive)")
    robust.add_argument("--scenario", action="append", help="undisturbed, drop, soft or random (repeatable; default undisturbed)")
    robust.add_argument("--vary", action="append", metavar="INST.VAR=LO:HI",
                        help="a range of the box (repeatable): a plant parameter (plant.body_mass=9:11) or a sensor error "
                             "(sensors.spring_deflection_offset=-1e-4:1e-4)")
    robust.add_argument("--samples", type=positive_int, help="seeded Monte Carlo samples of the box, besides its corners")
    robust.add_argument("--sampling", choices=("lhs", "uniform"), default="lhs",
                        help="Latin hypercube (default) or plain uniform samples")
    robust.add_argument("--seed", type=non_negative_int, default=0, help="seed of the samples (default 0)")
    robust.add_argument("--no-corners", action="store_true", help="run the samples only, not the box's corners")
    robust.add_argument("--terrain-seeds", metavar="FIRST..LAST",
                        help="scenario random: each case on one terrain; alone, one nominal run per seed; with --vary, "
                             "sample i on seed i (give --no-corners and one sample per seed)")
    robust.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value for every run (repeatable)")
    robust.add_argument("--fmu", action="append", metavar="INST=PATH", help="swap a component's FMU, e.g. an external controller")
    robust.add_argument("--system", help="a system file (TOML or SSP) of your own instead of the hopper: each case is judged "
                                          "by its --outputs (min, max, final, deviation from the nominal run)")
    robust.add_argument("--outputs", nargs="+", metavar="INST.VAR",
                        help="the outputs a --system study judges (default: every Real output)")
    robust.add_argument("--sensors", action="store_true", help="put the Sensors FMU in even when no sensors.* value is given")
    robust.add_argument("--step-size", type=positive_float, help="communication step [s] (default 1e-3, or a --system's own)")
    robust.add_argument("--coupling", choices=COUPLING_NAMES, help="coupling scheme (default gauss-seidel, or a --system's own)")
    length = robust.add_mutually_exclusive_group()
    length.add_argument("--stop-time", type=positive_float, help="end time [s] (default: 3 nominal periods)")
    length.add_argument("--hops", type=positive_int, help="run this many nominal periods")
    robust.add_argument("--processes", type=non_negative_int, help="local worker processes (default: 2, or $HOPPER_COSIM_PROCESSES)")
    robust.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    robust.add_argument("--force", action="store_true", help="replace the results of an earlier study in --out-dir")
    _add_output_folder(robust, None, "robustness.csv, summary.md, survival.png, deviation.png")
    robust.set_defaults(run=robustness_commands.robustness_command)

    targets = commands.add_parser("robustness-targets",
                                  help="the targets table: controllers on the uncertain robot, six robustness studies and verdicts")
    targets.add_argument("--controller", action="append", help=controller_help(None) + " (repeatable; default force and adaptive)")
    targets.add_argument("--step-size", action="append", type=positive_float,
                         help="communication step [s] (repeatable; default 1e-3 and 4e-3: row 1 at the first, rows 2 to 6 at each)")
    targets.add_argument("--rows", metavar="N,N", help="run these rows only (default all, 1 to 6)")
    targets.add_argument("--fmu", action="append", metavar="INST=PATH",
                         help="judge your controller in every row: swap it into the thesis law's system (controller=PATH; "
                              "other swaps go with it); ours only with --controller")
    targets.add_argument("--system", help="a hopper system file of your own (TOML or SSP, your controller in it), judged as --fmu is")
    targets.add_argument("--processes", type=non_negative_int, help="local worker processes (default: 2, or $HOPPER_COSIM_PROCESSES)")
    targets.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    targets.add_argument("--force", action="store_true", help="replace the results of an earlier run in --out-dir")
    _add_output_folder(targets, None, "targets.md, targets.json and a folder per step and row")
    targets.set_defaults(run=robustness_commands.targets_command)


def _add_reproduction_commands(commands) -> None:
    """``host-check``, ``reproduce`` and ``scenarios``."""
    host = commands.add_parser("host-check", help="can a native (C/C++) engine load these FMUs? prints what it needs")
    host.add_argument("fmu", nargs="+", help="FMU files (hopper-cosim build writes ours to ./build/fmus)")
    host.set_defaults(run=fmu_commands.host_check_command)

    reproduce = commands.add_parser("reproduce", help="the thesis's figures, metrics and claims (the main job)")
    _add_output_folder(reproduce, "reproduction", "figures, metrics.json, report.md")
    reproduce.add_argument("--step-size", type=positive_float, default=1e-3, help="communication step [s]")
    reproduce.add_argument("--no-sweep", action="store_true", help="skip the gain and inertia sweeps")
    reproduce.add_argument("--full-sweep", action="store_true", help="also search the best force bandwidth at each inertia")
    reproduce.add_argument("--controller", action="append", metavar="NAME",
                           help="a force controller to compare with the passive hopper (repeatable): "
                                + controller_help(None).replace("passive (locked motor), ", "")
                                + "; default: force and predictive")
    add_fmi_version_option(reproduce)
    reproduce.add_argument("--fmu", action="append", metavar="INST=PATH",
                           help="judge your controller beside ours: swap it into the thesis law's system (controller=PATH; "
                                "other swaps go with it); its claims, runs, figures and step sweep through the FMUs, and "
                                "'not available' where our monolithic reference is needed")
    reproduce.add_argument("--system", help="a hopper system file of your own (TOML or SSP, your controller in it), judged "
                                            "beside ours as --fmu is")
    reproduce.add_argument("--targets", type=Path, metavar="FILE",
                           help="targets.json of robustness-targets for the report (default: the table shipped with the project)")
    reproduce.set_defaults(run=study_commands.reproduce_command)

    scenarios = commands.add_parser("scenarios", help="the reference runs of every scenario and controller kind, and their key numbers")
    scenarios.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="override a parameter (repeatable)")
    scenarios.set_defaults(run=run_commands.scenarios_command)


def _add_fmu_commands(commands) -> None:
    """``build``, ``template`` and ``validate``."""
    build = commands.add_parser("build", help="build the plant, ground and controller FMUs from the sources")
    _add_output_folder(build, "build/fmus", "the FMUs, to take to other tools (runs keep their own in a user cache)")
    build.add_argument("--print-dir", action="store_true",
                       help="print only the folder's absolute path, for scripts: fmpy info \"$(hopper-cosim build --print-dir)\"/HopperPlant.fmu")
    build.add_argument("--force", action="store_true", help="rebuild even FMUs that are up to date")
    build.add_argument("--fmi-version", choices=("2", "3", "all"), default="2",
                       help="the FMI version of the Python FMUs: 2 (default: what every tool we exchange with imports, and "
                            "what the runs use), 3 (pythonfmu3; model names end in 3) or all; the C controller is built "
                            "in both versions either way")
    build.add_argument("--self-contained", action="store_true", help=_SELF_CONTAINED_HELP)
    build.set_defaults(run=fmu_commands.build_command)

    template = commands.add_parser("template", help="write the sources of a component of your own to start from: "
                                   "c-controller (an FMI 2.0 controller in plain C, with its build script)")
    template.add_argument("kind", choices=tuple(fmu_commands.TEMPLATES), help="; ".join(
        f"{name}: {what}" for name, (_, what) in fmu_commands.TEMPLATES.items()))
    _add_output_folder(template, None, "the template's files")
    template.add_argument("--force", action="store_true", help="replace files of the same names in --out-dir")
    template.set_defaults(run=fmu_commands.template_command)

    validate = commands.add_parser("validate", help="check FMUs against the FMI standard (fmpy.validation): exit 0 with warnings "
                                   "only (what hosts accept), 1 on errors, 2 for a file that is not an FMU")
    validate.add_argument("fmu", nargs="+", help="FMU files (hopper-cosim build writes ours to ./build/fmus)")
    validate.set_defaults(run=fmu_commands.validate_command)
