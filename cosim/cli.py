"""The ``hopper-cosim`` command line.

Exit codes: 0 success, 1 a simulation failed, 2 bad input (one line per problem, no traceback
unless ``--debug``).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(ValueError):
    """An error in what the user typed; printed without a traceback, exit code 2."""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _reference_command(args: argparse.Namespace) -> int:
    from .cases import reference_case
    from .reference import simulate_reference
    from .summary import format_summary

    try:
        case = reference_case(args.scenario, args.controller, args.set or [])
    except ValueError as error:
        raise BadInput(str(error)) from error
    stop = args.stop_time if args.stop_time is not None else 3.0 * case.nominal.period
    started = time.perf_counter()
    result = simulate_reference(case.plant, case.schedule, case.controller, stop)
    elapsed = time.perf_counter() - started
    path = result.to_csv(args.output)
    print(f"wrote {path} ({len(result.time)} rows, {elapsed:.2f} s)")
    print(format_summary([(f"{case.scenario}/{case.controller_kind}", case, result)]))
    return EXIT_OK


_INITIALIZATION_CALLS = ("instantiate", "set", "setString", "setupExperiment", "enterInitializationMode",
                         "exitInitializationMode")


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _run_command(args: argparse.Namespace) -> int:
    from .errors import StepFailedError, SystemDescriptionError
    from .master import Master
    from .physical import physical_warnings
    from .progress import ProgressBar
    from .runs import prepare_system

    try:
        system = prepare_system(args.scenario, args.controller, args.system, args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [])
        master = Master(system, step_timeout=args.step_timeout, discard_retries=args.discard_retries,
                        stop_on_warning=args.stop_on_warning)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    for warning in master.warnings:
        print(f"hopper-cosim: warning: {warning}", file=sys.stderr)
    output = Path(args.output)
    incomplete = output.with_name(output.stem + ".incomplete.csv")
    bar = ProgressBar(f"{args.scenario or 'run'}")
    started = time.perf_counter()
    # Ctrl-C only raises a flag; the run stops between two steps. Raised inside an FMU's own
    # Python code the interrupt would turn into an fmi2Fatal of that FMU instead.
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))

    def progress(fraction: float) -> None:
        if interrupted:
            raise KeyboardInterrupt
        bar(fraction)

    try:
        result = master.run(progress=progress)
    except StepFailedError as error:
        bar.close()
        if error.call == "load binary":
            # No binary for this platform, or one that does not load here: an unusable FMU.
            raise BadInput(f"{error.instance}: {error.detail}") from error
        if error.call in _INITIALIZATION_CALLS:
            # The FMU refused its parameters or start values: bad input, not a failed simulation.
            # The FMU's own reason is its last error-level message (pythonfmu adds a generic fatal one).
            reasons = [line for line in error.log if line.startswith("[error]")] or error.log
            log = f": {reasons[-1]}" if reasons else ""
            raise BadInput(f"{error.instance} refused its start values in {error.call}{log}") from error
        _keep_partial(error.result, incomplete)
        print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        bar.close()
        _keep_partial(master.result(), incomplete)
        print("hopper-cosim: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGINT, previous)
    bar.close()
    elapsed = time.perf_counter() - started
    path = result.to_csv(output)
    simulated = master.stop - master.start
    print(f"wrote {path} ({len(result.time)} rows, {simulated / elapsed:.1f} x real time, {elapsed:.2f} s)")
    for warning in result.metadata.get("warnings", []) + physical_warnings(result):
        print(f"hopper-cosim: warning: {warning}", file=sys.stderr)
    return EXIT_OK


def _keep_partial(result, path: Path) -> None:
    """Write the samples of a run that stopped early, marked incomplete, beside the output."""
    if len(result.time):
        result.complete = False
        result.to_csv(path)
        print(f"hopper-cosim: samples up to t = {result.time[-1]!r} s kept in {path} (marked incomplete)", file=sys.stderr)


def _reproduce_command(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    out = Path(args.out)
    data = reproduce(out, args.step_size, sweep=not args.no_sweep, full_sweep=args.full_sweep)
    claims = data["claims"]["reference"]
    for claim in claims:
        print(f"claim {claim['number']}: {'reproduced' if claim['holds'] else 'NOT reproduced'}  ({claim['measured']})")
    print(f"see {out / 'report.md'}")
    return EXIT_OK


def _export_ssp_command(args: argparse.Namespace) -> int:
    from .errors import SystemDescriptionError
    from .runs import prepare_system
    from .ssp import export_ssp

    try:
        system = prepare_system(args.scenario, args.controller, args.system, args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [])
        path = export_ssp(system, args.output)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    print(f"wrote {path}")
    return EXIT_OK


def _host_check_command(args: argparse.Namespace) -> int:
    from .errors import SystemDescriptionError
    from .hosting import check_native_host, is_missing_python_symbol, native_host_hint

    status = EXIT_OK
    hint = False
    for name in args.fmu:
        try:
            check = check_native_host(Path(name))
        except (RuntimeError, SystemDescriptionError) as error:
            print(f"{name}: cannot check: {error}")
            status = EXIT_FAILED
            continue
        if check.loads:
            print(f"{name}: loads in a native host")
            continue
        print(f"{name}: fails in a native host: {check.plain}")
        if is_missing_python_symbol(check.plain):
            hint = True
            print(f"{name}: with libpython preloaded: {'loads' if check.loads_with_preload else check.preloaded}")
        if not check.loads_with_preload:
            status = EXIT_FAILED
    if hint:
        print(f"hint: {native_host_hint()}")
    return status


def _sweep_command(args: argparse.Namespace) -> int:
    from .builtin import resolve_builtin
    from .errors import SystemDescriptionError
    from .executors import bundle_fmus, make_executor
    from .sweep import grid_study, parse_grid, parse_seeds, sensitivity_study, write_grid, write_sensitivity

    try:
        grid = parse_grid(args.grid or [])
        seeds = parse_seeds(args.terrain_seeds) if args.terrain_seeds else None
        steps = args.step_sizes or [1e-3]
        from .runs import prepare_system

        prepare_system(args.scenario, args.controller, step_size=steps[0], assignments=args.set or [])  # check early
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    fmus = [resolve_builtin(f"builtin:{name}")
            for name in ("HopperPlant", "Ground", "ForceController", "ForceControllerC", "ForceControllerC3")]
    out = Path(args.out)
    started = time.perf_counter()
    with make_executor(bundle_fmus(fmus), args.scheduler, args.processes) as executor:
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
        if not grid and not seeds and len(steps) >= 2:
            study = sensitivity_study(args.scenario, args.controller, steps, executor, args.coupling, tuple(args.set or []))
            files = write_sensitivity(study, out)
            print(f"{len(steps)} step sizes on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
            print(f"observed order of convergence: {study['order_rms']:.2f} (RMS CoM error), {study['order_max']:.2f} (max)")
            largest = study["largest_rejecting_step"]
            print(f"largest step that still rejects the disturbance ({study['criterion']}): "
                  + (f"{largest:g} s" if largest else "none of the steps"))
            failed = [r for r in study["rows"] if r.get("error")]
        else:
            study = grid_study(args.scenario, args.controller, grid, seeds, steps, executor, args.coupling,
                               tuple(args.set or []))
            files = write_grid(study, out)
            failed = [r for r in study["rows"] if r["error"]]
            print(f"{len(study['rows'])} runs on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
    for row in failed:
        print(f"hopper-cosim: warning: run failed: {row['error']}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK


def _scenarios_command(args: argparse.Namespace) -> int:
    from .cases import CONTROLLERS, reference_case
    from .reference import simulate_reference
    from .summary import format_summary
    from ground import SCENARIOS

    rows = []
    for name in SCENARIOS:
        for kind in CONTROLLERS:
            case = reference_case(name, kind, args.set or [])
            result = simulate_reference(case.plant, case.schedule, case.controller, 3.0 * case.nominal.period)
            rows.append((f"{name}/{kind}", case, result))
    print(format_summary(rows))
    return EXIT_OK


def _build_command(args: argparse.Namespace) -> int:
    from fmus.build import build_fmus, default_build_dir

    out = Path(args.out) if args.out else default_build_dir()
    started = time.perf_counter()
    paths = build_fmus(out, only_stale=not args.force)
    for path in paths:
        print(path)
    print(f"{len(paths)} FMUs in {out} ({time.perf_counter() - started:.2f} s)")
    return EXIT_OK


def _validate_command(args: argparse.Namespace) -> int:
    from .validation import validate_fmu_file

    failed = False
    for name in args.fmu:
        problems = validate_fmu_file(Path(name))
        if problems:
            failed = True
            for problem in problems:
                print(f"{name}: {problem}")
        else:
            print(f"{name}: no problems")
    return EXIT_FAILED if failed else EXIT_OK


def _add_system_options(parser: argparse.ArgumentParser) -> None:
    """The options that shape a system, shared by run and export-ssp."""
    parser.add_argument("--step-size", type=_positive_float, help="communication step [s] (default: the system's)")
    parser.add_argument("--stop-time", type=_positive_float, help="end time [s] (default: 3 nominal periods)")
    parser.add_argument("--coupling", choices=["gauss-seidel", "jacobi"], help="coupling scheme")
    parser.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value (repeatable)")
    parser.add_argument("--fmu", action="append", metavar="INST=PATH", help="swap a component's FMU (repeatable)")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hopper-cosim",
        description="FMI co-simulation of a force-controlled series-elastic hopper (Koepl 2009): build the FMUs, "
                    "run scenarios, sweep step sizes and parameters, reproduce the thesis.",
        epilog="Exit codes: 0 success, 1 a simulation failed, 2 bad input, 130 interrupted.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    commands = parser.add_subparsers(dest="command", required=True)

    reference = commands.add_parser("reference", help="monolithic reference run (one stiff ODE) to CSV")
    reference.add_argument("scenario", help="undisturbed, drop or soft")
    reference.add_argument("--controller", default="force", help="passive (locked motor) or force (default)")
    reference.add_argument("--stop-time", type=_positive_float, help="end time [s] (default: 3 nominal periods)")
    reference.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="override a parameter (repeatable)")
    reference.add_argument("--output", required=True, help="CSV file to write")
    reference.set_defaults(run=_reference_command)

    run = commands.add_parser("run", help="co-simulate a scenario through the FMUs, to CSV")
    run.add_argument("scenario", nargs="?", help="undisturbed, drop, soft or random (sets ground.scenario)")
    run.add_argument("--controller", default="force",
                     help="passive, force (Python controller FMU), force-c (C, FMI 2) or force-c3 (C, FMI 3)")
    run.add_argument("--system", help="a system file (TOML) or an SSP 1.0 archive instead of the shipped system")
    _add_system_options(run)
    run.add_argument("--step-timeout", type=_positive_float, help="per-step time limit of a component [s]")
    run.add_argument("--discard-retries", type=_non_negative_int, default=0,
                     help="on fmi2Discard, retry the step as 2, 4, ... sub-steps, up to N halvings")
    run.add_argument("--stop-on-warning", action="store_true", help="stop when an FMU returns fmi2Warning")
    run.add_argument("--output", required=True, help="CSV file to write")
    run.set_defaults(run=_run_command)

    export = commands.add_parser("export-ssp", help="write a system (with its FMUs) as an SSP 1.0 archive")
    export.add_argument("system", nargs="?", help="system file (TOML or SSP); default: the shipped one of --controller")
    export.add_argument("--scenario", help="sets ground.scenario (undisturbed, drop, soft, random)")
    export.add_argument("--controller", default="force", help="passive, force or force-c (when no system file is given)")
    _add_system_options(export)
    export.add_argument("--output", required=True, help="SSP file to write")
    export.set_defaults(run=_export_ssp_command)

    sweep = commands.add_parser("sweep", help="step-size sensitivity, or a grid of parameters and terrains")
    sweep.add_argument("scenario", help="undisturbed, drop, soft or random")
    sweep.add_argument("--controller", default="force", help="passive, force or force-c")
    sweep.add_argument("--step-sizes", type=_positive_float, nargs="+", metavar="H",
                       help="communication steps [s]; two or more alone make a sensitivity study")
    sweep.add_argument("--coupling", choices=["gauss-seidel", "jacobi"], default="gauss-seidel")
    sweep.add_argument("--grid", action="append", metavar="INST.VAR=V1,V2,...", help="a swept parameter (repeatable)")
    sweep.add_argument("--terrain-seeds", metavar="FIRST..LAST", help="random terrains with these seeds (scenario random)")
    sweep.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value for every run")
    sweep.add_argument("--processes", type=_non_negative_int, help="local worker processes (default: 2)")
    sweep.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    sweep.add_argument("--out", required=True, help="output folder")
    sweep.set_defaults(run=_sweep_command)

    host = commands.add_parser("host-check", help="can a native (C/C++) engine load these FMUs? prints what it needs")
    host.add_argument("fmu", nargs="+", help="FMU files")
    host.set_defaults(run=_host_check_command)

    reproduce = commands.add_parser("reproduce", help="the thesis's figures, metrics and claims (the main job)")
    reproduce.add_argument("--out", default="reproduction", help="output folder (default: ./reproduction)")
    reproduce.add_argument("--step-size", type=_positive_float, default=1e-3, help="communication step [s]")
    reproduce.add_argument("--no-sweep", action="store_true", help="skip the gain and inertia sweeps")
    reproduce.add_argument("--full-sweep", action="store_true", help="also search the best force bandwidth at each inertia")
    reproduce.set_defaults(run=_reproduce_command)

    scenarios = commands.add_parser("scenarios", help="the six reference runs and their key numbers")
    scenarios.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="override a parameter (repeatable)")
    scenarios.set_defaults(run=_scenarios_command)

    build = commands.add_parser("build", help="build the plant, ground and controller FMUs from the sources")
    build.add_argument("--out", help="destination folder (default: build/fmus in a checkout, else a user cache)")
    build.add_argument("--force", action="store_true", help="rebuild even FMUs that are up to date")
    build.set_defaults(run=_build_command)

    validate = commands.add_parser("validate", help="check FMUs against the FMI standard (fmpy.validation)")
    validate.add_argument("fmu", nargs="+", help="FMU files")
    validate.set_defaults(run=_validate_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    from .errors import ComponentError, SystemDescriptionError

    try:
        return args.run(args)
    except (BadInput, SystemDescriptionError) as error:
        if args.debug:
            raise
        for line in str(error).splitlines():
            print(f"hopper-cosim: error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ComponentError, RuntimeError, ArithmeticError, OSError) as error:
        if args.debug:
            raise
        print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
