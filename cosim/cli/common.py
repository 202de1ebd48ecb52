"""What every command shares: exit codes, the bad-input error, option types, system options."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from cosim.engine.coupling import COUPLING_NAMES, coupling_named

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "EXIT_WARNED", "EXIT_INTERRUPTED", "BadInput", "positive_float",
           "non_negative_int", "positive_int", "add_system_options", "output_folder", "output_file", "report_failed_runs",
           "journaled_executor", "sweep_output_folder", "NUMBER_TYPES"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
# ``run --strict``: the run finished and its result is written, but with a warning (a physically
# invalid state, an FMU's fmi2Warning): a code of its own, so that a script can tell.
EXIT_WARNED = 3


class BadInput(ValueError):
    """An error in what the user typed; printed without a traceback, exit code 2."""


def loop_rule_of(system) -> str:
    """How ``system``'s coupling orders an algebraic loop, for an export's checks; its name is
    looked up in the one registry (an unknown one is a :class:`SystemDescriptionError`)."""
    return coupling_named(system.experiment.coupling, f"{system.source}: [experiment] coupling").loop_rule


def report_failed_runs(failed: list[dict], total: int) -> int:
    """Each failed run of a study on standard error, then how many of ``total`` failed; the
    study's exit code (1 when any failed)."""
    import sys

    for row in failed:
        print(f"hopper-cosim: warning: run failed: {row['error']}", file=sys.stderr)
    if failed:
        print(f"hopper-cosim: {len(failed)} of {total} runs failed (rows with an error in the table); exit code {EXIT_FAILED}",
              file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK


def sweep_output_folder(args: argparse.Namespace) -> Path:
    """A sweep's ``--out-dir``, made now; with ``--resume`` it must hold a journal, and nothing
    is made when it does not (a mistyped folder would be left behind empty).

    Raises
    ------
    BadInput
        For ``--resume`` without a journal in the folder, or a folder that cannot be made.
    """
    from cosim.studies.journal import Journal

    if args.resume and not Journal.exists_in(Path(args.out)):
        raise BadInput(f"--resume: no journal of an interrupted sweep in --out-dir {args.out}, so nothing to finish; "
                       "run the sweep without --resume to start it")
    return output_folder(args.out, "--out-dir")


def journaled_executor(args: argparse.Namespace, out: Path, key: dict, bundle):
    """The executor of a sweep into ``out``, with its journal (:mod:`cosim.studies.journal`):
    ``key`` is what identifies the sweep; ``--resume`` and ``--force`` decide what an earlier
    journal or table in ``out`` means. Returns ``(executor, journal)``.

    Raises
    ------
    BadInput
        For an earlier journal or table without ``--resume`` or ``--force``, a resume of another
        sweep (naming what differs), or a Dask scheduler that does not answer.
    """
    from cosim.errors import SystemDescriptionError
    from cosim.studies.executors import make_executor
    from cosim.studies.journal import Journal
    from cosim.studies.tasks import lost_run

    journal = Journal(out, key)
    if Journal.exists_in(out) and not (args.resume or args.force):
        raise BadInput(f"--out-dir {args.out}: holds the journal of an interrupted sweep ({journal.finished_runs()} runs finished); "
                       f"--resume to run only the missing ones, or --force to start over")
    earlier = [name for name in ("sensitivity.csv", "sweep.csv") if (out / name).exists()]
    if earlier and not (args.force or args.resume):
        raise BadInput(f"--out-dir {args.out}: holds {earlier[0]} from an earlier sweep; give another folder, or --force to replace it")
    try:
        journal.start(resume=args.resume)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from None
    try:  # a Dask executor first asks whether a scheduler answers at the address
        executor = make_executor(bundle, args.scheduler, args.processes, args.retries)
    except SystemDescriptionError as error:
        raise BadInput(str(error)) from None
    executor.journal, executor.lost = journal, lost_run
    if args.resume:
        print(f"resuming: {journal.finished_runs()} finished runs in {journal.folder}; running the rest")
    return executor, journal


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _integer_at_least(text: str, lowest: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < lowest:
        raise argparse.ArgumentTypeError(f"must be >= {lowest}, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    return _integer_at_least(text, 0)


def positive_int(text: str) -> int:
    return _integer_at_least(text, 1)


NUMBER_TYPES = (positive_float, non_negative_int, positive_int, int, float)
"""The types of the options that take one number (cosim.cli finds those options by them)."""


def instance_list(text: str) -> tuple[str, ...]:
    """``--order A,B,C`` as a tuple of instance names."""
    names = tuple(name.strip() for name in text.split(","))
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected instance names separated by commas, got {text!r}")
    return names


def add_fmi_version_option(parser: argparse.ArgumentParser) -> None:
    """``--fmi-version 2|3``: the FMI version of our Python FMUs in the system."""
    parser.add_argument("--fmi-version", choices=("2", "3"), default="2",
                        help="run our Python FMUs (plant, ground, controllers, sensors) as FMI 2.0 (default) or FMI 3.0 "
                             "FMUs; the same numbers either way")


def add_system_options(parser: argparse.ArgumentParser) -> None:
    """The options that shape a system, shared by run and export-ssp."""
    parser.add_argument("--step-size", type=positive_float, help="communication step [s] (default: the system's)")
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--stop-time", type=positive_float, help="end time [s] (default: 3 nominal periods)")
    length.add_argument("--hops", type=positive_int, help="run this many nominal periods of the plant's start values")
    parser.add_argument("--coupling", choices=COUPLING_NAMES, help="coupling scheme (default: the system's)")
    parser.add_argument("--order", type=instance_list, metavar="A,B,...",
                        help="Gauss-Seidel stepping order, every instance once (default: the system's, else derived from direct feedthrough)")
    parser.add_argument("--tolerance", type=positive_float,
                        help="relative tolerance passed to every FMU at its setup (default: the system's, else each FMU's own default)")
    parser.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value (repeatable)")
    parser.add_argument("--fmu", action="append", metavar="INST=PATH", help="swap a component's FMU (repeatable)")
    parser.add_argument("--sensors", action="store_true",
                        help="put the Sensors FMU between the plant's measurements and the controller (ideal unless "
                             "--set sensors.NAME=VALUE gives errors: offset, gain, noise, quantization, delay)")
    add_fmi_version_option(parser)
    parser.add_argument("--isolate", action="append", metavar="INST", default=[],
                        help="host this component's FMU in a process of its own, so that its crash or hang is a step "
                             "failure rather than the end of the run (repeatable)")


def output_folder(name: str | os.PathLike, option: str, given: str | None = None) -> Path:
    """The folder ``name`` of ``option``, made now (with its parents) so a path that cannot be
    made is bad input before any work starts, not a failure at the end.

    Raises
    ------
    BadInput
        When the folder cannot be made or written to.
    """
    return _writable_folder(Path(name), f"{option} {given or repr(str(name))}", make=True)


def _writable_folder(folder: Path, said: str, make: bool) -> Path:
    """``folder``, checked (and made, with its parents, if ``make``) for an output; ``said``
    starts each message (the option and what the user typed).

    Raises
    ------
    BadInput
        For a file in the way, a folder that cannot be made (or, without ``make``, is missing),
        or one that cannot be written to.
    """
    in_the_way = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
    if in_the_way is not None:
        raise BadInput(f"{said}: the file {str(in_the_way)!r} is in the way (a folder of that name is needed)")
    if make:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise BadInput(f"{said}: cannot make the folder {str(folder)!r}: {error.strerror or error}") from error
    elif not folder.is_dir():
        raise BadInput(f"{said}: the folder {str(folder)!r} does not exist (make it first; only --out-dir folders are made)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BadInput(f"{said}: the folder {str(folder)!r} is not writable")
    return folder


def output_file(name: str | os.PathLike, option: str = "--output", formats: tuple[str, ...] | None = None) -> Path:
    """The file ``name`` of ``option``, in a folder that exists and can be written to;
    ``formats``, when given, are the extensions it may have.

    A missing folder is not made: a mistyped path would otherwise become a tree of folders
    (``/nonexistent/dir/`` at the root), where ``--out-dir`` names a folder to make.

    Raises
    ------
    BadInput
        For another extension, a folder given as the file, or a folder that is missing, is a
        file, or cannot be written to.
    """
    path = Path(name)
    said = f"{option} {str(name)!r}"
    if formats is not None and path.suffix.lower() not in formats:
        raise BadInput(f"{said}: write a {', '.join(formats)} file (the extension picks the format)")
    if path.is_dir():
        raise BadInput(f"{said}: is a folder, expected a file name")
    _writable_folder(path.parent, said, make=False)
    return path
