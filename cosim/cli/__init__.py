"""The ``hopper-cosim`` command line.

Exit codes: 0 success, 1 a simulation failed, 2 bad input (one line per problem, no traceback
unless ``--debug``), 3 a run finished with warnings (``run --strict``), 130 interrupted. :mod:`cosim.cli.parser` holds the commands and options,
one module per command group runs them.
"""

from __future__ import annotations

import sys

from cosim import interruption

__all__ = ["main", "console_main", "exit_skipping_library_destructors"]


def _number_options(parser) -> frozenset[str]:
    """Every option of ``parser`` and its commands that takes one number (its type is one of
    :data:`cosim.cli.common.NUMBER_TYPES`): read from the parser, so that none is forgotten."""
    from cosim.cli.common import NUMBER_TYPES

    found, parsers = set(), [parser, *getattr(parser, "command_parsers", {}).values()]
    for each in parsers:
        for action in each._actions:
            if action.option_strings and action.nargs is None and action.type in NUMBER_TYPES:
                found.update(action.option_strings)
    return frozenset(found)


def _negative_values_attached(argv: list[str], number_options: frozenset[str]) -> list[str]:
    """``--step-size -1e-3`` as ``--step-size=-1e-3``: a negative value after an option that
    takes one number is taken as its value, so the option's own check answers, rather than read
    by argparse as another option ("expected one argument")."""
    joined, skip = [], False
    for position, token in enumerate(argv):
        if skip:
            skip = False
            continue
        following = argv[position + 1] if position + 1 < len(argv) else None
        if token in number_options and following is not None and following.startswith("-") and _is_number(following):
            joined.append(f"{token}={following}")
            skip = True
        else:
            joined.append(token)
    return joined


def _unrecognized(parser, args, extras: list[str]) -> None:
    """Refuse ``extras`` as the command's own parser does (its usage, exit 2), naming the option
    each mistyped one is nearest to, as every other typo is answered."""
    from cosim.errors import did_you_mean

    command = getattr(parser, "command_parsers", {}).get(getattr(args, "command", None), parser)
    known = [option for action in command._actions for option in action.option_strings]
    hints = "".join(did_you_mean(token.split("=", 1)[0], known) for token in extras if token.startswith("--"))
    command.error(f"unrecognized arguments: {' '.join(extras)}{hints}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    import signal
    import threading

    from cosim.cli.parser import build_parser

    # Line by line even into a pipe or a log, so results and the progress on stderr interleave
    # in the order they happened.
    if hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(line_buffering=True)
    parser = build_parser()
    typed = sys.argv[1:] if argv is None else list(argv)
    args, extras = parser.parse_known_args(_negative_values_attached(typed, _number_options(parser)))
    if extras:
        _unrecognized(parser, args, extras)
    args.typed = typed  # for the line that says how to finish an interrupted sweep
    # Ctrl-C raises KeyboardInterrupt as usual, and is remembered: raised inside an FMU's own
    # Python code it comes back as that FMU's failure, which is then still an interruption.
    interruption.clear()

    def interrupt(signum, frame) -> None:
        interruption.record(signum)
        if interruption.deferring():  # inside a call that must not be broken; raised when it returns
            return
        raise KeyboardInterrupt

    # Python drops an exception raised in a destructor or a weakref callback ("Exception
    # ignored in ..."): a Ctrl-C that lands there is delivered again to the main thread, so the
    # command still stops instead of running to its end.
    previous_hook = sys.unraisablehook

    def redeliver(unraisable) -> None:
        if interruption.requested() and issubclass(unraisable.exc_type, KeyboardInterrupt) and not interruption.deferring():
            import _thread

            # From another thread, a moment later, so that it arrives once this hook (where it
            # would be dropped again) has returned.
            timer = threading.Timer(0.02, _thread.interrupt_main, args=(signal.SIGINT,))
            timer.daemon = True
            timer.start()
            return
        previous_hook(unraisable)

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, interrupt) if in_main_thread else None
    if in_main_thread:
        sys.unraisablehook = redeliver
    try:
        return _run(args)
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, previous)
            sys.unraisablehook = previous_hook


def _run(args) -> int:
    """The command, its errors as one-line messages and exit codes (a Ctrl-C, however it
    surfaces, as exit code 130)."""
    from cosim.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, BadInput
    from cosim.errors import ComponentError, SystemDescriptionError

    try:
        if getattr(args, "processes", 0) is None:  # a study's workers: the default, checked before anything is made
            from cosim.studies.executors import default_processes

            args.processes = default_processes()
        return args.run(args)
    except KeyboardInterrupt:
        return _interrupted(args)
    except (BadInput, SystemDescriptionError) as error:
        if interruption.requested():
            return _interrupted(args)
        if args.debug:
            raise
        for line in str(error).splitlines():
            print(f"hopper-cosim: error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ComponentError, RuntimeError, ArithmeticError, OSError) as error:
        if interruption.requested():
            return _interrupted(args)
        if args.debug:
            raise
        print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED


def _interrupted(args) -> int:
    """One line for Ctrl-C (workers and scratch folders are gone by now), exit code 130; for a
    sweep that left a journal, a second line with the command that finishes it."""
    import signal

    from cosim.cli.common import EXIT_INTERRUPTED

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C while leaving changes nothing
    print("hopper-cosim: interrupted", file=sys.stderr)
    hint = _resume_hint(args)
    if hint:
        print(f"hopper-cosim: {hint}", file=sys.stderr)
    return EXIT_INTERRUPTED


def _resume_hint(args) -> str | None:
    """How to finish an interrupted sweep from its journal, or None (no sweep, no journal)."""
    import shlex
    from pathlib import Path

    from cosim.studies.journal import Journal

    if getattr(args, "command", None) != "sweep" or not getattr(args, "out", None) or not Journal.exists_in(Path(args.out)):
        return None
    journal = Journal(Path(args.out), {})
    again = [word for word in args.typed if word not in ("--force", "--resume")] + ["--resume"]
    return (f"{journal.finished_runs()} finished runs are kept in {journal.folder}; finish the sweep with: "
            f"hopper-cosim {shlex.join(again)}")


def exit_skipping_library_destructors(code: int) -> None:
    """End the process with ``code`` after Python's own exit handlers, but without the C
    library destructors that ``exit()`` would run.

    pythonfmu 0.7's binary registers a destructor, ``finalizePythonInterpreter``, that reads
    memory a C++ exit handler has already freed (valgrind: "Invalid read ... inside a block of
    size 128 free'd"); depending on the heap's layout the process then aborts at exit with
    "corrupted double-linked list" (exit code 134) after everything was written. Our FMUs' loader
    releases that state first (fmus/c/python_loader.c, loader_instantiated), but an FMU built by
    plain pythonfmu has no loader; pythonfmu PR #213 reworked that unload path, and until a
    release has it, a process that loaded a pythonfmu FMU leaves this way. Our exit handlers
    (scratch folders) still run.
    """
    import atexit
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    atexit._run_exitfuncs()
    os._exit(code)


def console_main() -> None:
    """The ``hopper-cosim`` console script: :func:`main`, then a clean exit with its code."""
    try:
        code = main()
    except SystemExit as stop:  # argparse: --help, --version, usage errors
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 2)
        if not isinstance(stop.code, int) and stop.code is not None:
            print(stop.code, file=sys.stderr)
    exit_skipping_library_destructors(code)


if __name__ == "__main__":
    console_main()
