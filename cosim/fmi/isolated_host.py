"""The child process that hosts one isolated FMU: ``python -m cosim.fmi.isolated_host FD NAME PATH``.

It opens the FMU as the master would in process and answers the requests of
:class:`cosim.fmi.isolation.IsolatedComponent` over the connection on file descriptor ``FD``
(:mod:`multiprocessing.connection` framing, pickled tuples). Requests are ``(operation,
arguments)``; every one is answered with ``(True, value)`` or ``(False, error)``, except a
``write``, which is not answered so that setting inputs costs no round trip: an error it raises
is kept and given as the answer to the next request. A ``do_step`` is answered with its status
and the values of every reader made so far, read at the step's end, so that the master's reads
of the outputs after a step cost no round trip either.

It exits when the master closes the connection or frees the component, and (checked every
second) when the master's process is gone, removing its scratch folders.
"""

from __future__ import annotations

import os
import signal
import sys
from multiprocessing.connection import Connection

from cosim.errors import ComponentError, SystemDescriptionError, TerminationRequested
from cosim.processes import SPIN, leave_orphaned, wait_briefly, watch_parent

__all__ = ["serve", "encode_error", "decode_error"]

# What the master may ask of the hosted component, by name; the rest are the host's own.
_CALLS = frozenset({"instantiate", "setup_experiment", "enter_initialization", "exit_initialization", "setup", "do_step",
                    "terminate", "free", "log_messages", "set_string", "set_binary", "default_tolerance"})


def encode_error(error: BaseException) -> tuple:
    """An exception as plain data that crosses the pipe whatever its class."""
    if isinstance(error, TerminationRequested):
        return ("terminated", error.instance, error.time, error.status, error.log, error.completed)
    if isinstance(error, ComponentError):
        return ("component", error.instance, error.call, error.time, error.detail, error.status, error.log)
    if isinstance(error, SystemDescriptionError):
        return ("description", error.problems)
    return ("other", type(error).__name__, str(error))


def decode_error(data: tuple) -> Exception:
    """The exception :func:`encode_error` described."""
    kind, *fields = data
    if kind == "terminated":
        instance, time, status, log, completed = fields
        return TerminationRequested(instance, time, status, log, completed)
    if kind == "component":
        return ComponentError(*fields)
    if kind == "description":
        return SystemDescriptionError(fields[0])
    name, text = fields
    return RuntimeError(f"{name}: {text}")


def serve(connection: Connection, name: str, path: str) -> None:
    """Answer requests until the connection closes or the component is freed."""
    from cosim.fmi import open_fmu_component

    component = open_fmu_component(name, path)
    readers, writers, states = {}, {}, {}
    kept_error = None
    while True:
        try:
            wait_briefly(connection, SPIN / 2)  # shorter: other isolated components may be waiting for a core
            operation, arguments = connection.recv()
        except (EOFError, OSError):
            component.free()
            return
        if operation == "write":
            number, values = arguments
            try:
                writers[number](values)
            except Exception as error:  # noqa: BLE001 - answered with the next request
                kept_error = kept_error or error
            continue
        if kept_error is not None:
            connection.send((False, encode_error(kept_error)))
            kept_error = None
            continue
        try:
            value = _answer(component, operation, arguments, readers, writers, states)
        except Exception as error:  # noqa: BLE001 - every failure goes back to the master
            connection.send((False, encode_error(error)))
            continue
        connection.send((True, value))
        if operation == "free":
            return


def _answer(component, operation: str, arguments, readers: dict, writers: dict, states: dict):
    """The value one request asks of ``component`` (None for a call that returns nothing);
    ``readers``, ``writers`` and ``states`` are what earlier requests made, by number."""
    if operation == "read":
        return readers[arguments[0]]()
    if operation in ("reader", "writer", "text_reader"):
        number, names = arguments
        (writers if operation == "writer" else readers)[number] = getattr(component, operation)(names)
        return None
    if operation == "save_state":
        state = component.save_state()
        states[id(state)] = state
        return id(state)
    if operation in ("restore_state", "discard_state"):
        getattr(component, operation)(states[arguments[0]])
        if operation == "discard_state":
            del states[arguments[0]]
        return None
    if operation == "do_step":
        status = component.do_step(*arguments)
        return status, {number: read() for number, read in readers.items()}
    if operation in _CALLS:
        return getattr(component, operation)(*arguments)
    raise ValueError(f"isolated host: no operation {operation!r}")


def main(argv: list[str]) -> None:
    descriptor, name, path, parent = argv
    # Ctrl-C reaches the whole process group; the master decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(int(parent), leave_orphaned)
    serve(Connection(int(descriptor)), name, path)
    from cosim.scratch import remove_own_folders

    remove_own_folders()
    sys.stdout.flush()
    # Leave without the C library's exit handlers, as the command line does (a pythonfmu FMU's
    # binary registers one that crashes at exit: cosim.cli.exit_skipping_library_destructors).
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1:])
