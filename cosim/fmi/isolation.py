"""An FMU hosted in a child process, so that its crash is a step failure instead of the master's.

:class:`IsolatedComponent` is a :class:`~cosim.fmi.component.Component` whose FMI calls go to
a child process (:mod:`cosim.fmi.isolated_host`) over a socket pair. The model description is
read here (it is XML, no native code); the FMU's binary is loaded only in the child. A segfault,
an abort, an ``exit()`` or a hang in the FMU ends or blocks the child alone: the master gets a
:class:`~cosim.errors.ComponentError` naming the component, the call, the time and how the
child ended, and saves the samples it has, as for any failed step. With a per-step time limit
the child of a hung FMU is killed.

The numbers are those of the FMU in process (the same code runs on the same inputs, and values
cross the pipe as Python floats, bit for bit). The cost is a round trip per doStep: setting
inputs is not answered (an error comes with the next answer), and the answer to a doStep holds
the values of every reader at the step's end, which the reads after it return until the next
write or step (``benchmarks/bench_isolation.py`` measures it). The compiled pass makes FMI calls from C
into the process's own FMUs, so a system with an isolated component is stepped by the Python
pass (``metadata["stepping"]`` says so).

The idea follows the proxy hosts of libcosim / ecos (``proxyfmu``) and FMPy's remoting, which
host an FMU in a server process for the same reason.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from cosim.errors import ComponentError
from cosim.fmi.component import Component
from cosim.processes import how_it_ended, wait_briefly

__all__ = ["IsolatedComponent"]

# The FMI call each request stands for, for messages.
_FMI_CALLS = {"instantiate": "instantiate", "setup_experiment": "setupExperiment", "enter_initialization": "enterInitializationMode",
              "exit_initialization": "exitInitializationMode", "setup": "setupExperiment", "do_step": "doStep",
              "terminate": "terminate", "free": "freeInstance", "read": "get values", "write": "set values",
              "reader": "get values", "writer": "set values", "text_reader": "get values", "set_string": "set values",
              "set_binary": "set values", "save_state": "getFMUstate", "restore_state": "setFMUstate",
              "discard_state": "freeFMUstate", "log_messages": "log", "default_tolerance": "model description"}

# How long freeing may take before the child is killed [s].
_FREE_WAIT = 5.0


class IsolatedComponent(Component):
    """The FMU at ``path`` as a component, hosted in a child process.

    Parameters
    ----------
    name : str
        Instance name.
    path : Path
        The FMU file.
    """

    def __init__(self, name: str, path: str | os.PathLike) -> None:
        from cosim.fmi import open_fmu_component

        self._described = open_fmu_component(name, Path(path))  # the model description; never instantiated here
        self.name, self.path = name, Path(path)
        self.variables = self._described.variables
        self.arrays, self.structural, self.fmi3_types = self._described.arrays, self._described.structural, self._described.fmi3_types
        self._process: subprocess.Popen | None = None
        self._connection = None
        self._handles = 0
        self._time: float | None = None
        self._log: list[str] = []
        self._ended: str | None = None  # how the child ended, once it has
        # Reader values sent with the last doStep's answer, valid until the next write or call
        # that may change the FMU's state.
        self._fresh: dict[int, list] = {}

    # -- what the model description says ----------------------------------------------------------
    def output_dependencies(self):
        return self._described.output_dependencies()

    def capability(self, flag: str):
        return self._described.capability(flag)

    @property
    def can_save_state(self) -> bool:
        return self._described.can_save_state

    @property
    def isolated(self) -> bool:
        return True

    @property
    def pid(self) -> int | None:
        """The child's process id (None before :meth:`instantiate` and after :meth:`free`)."""
        return self._process.pid if self._process is not None else None

    # -- the child --------------------------------------------------------------------------------
    def _start(self) -> None:
        ours, theirs = multiprocessing.Pipe(duplex=True)
        descriptor = theirs.fileno()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "cosim.fmi.isolated_host", str(descriptor), self.name, str(self.path.resolve()), str(os.getpid())],
            pass_fds=[descriptor], stdin=subprocess.DEVNULL)
        theirs.close()
        self._connection = ours

    def _died(self, operation: str) -> ComponentError:
        """The error for a child that ended (or was killed) while ``operation`` was asked."""
        if self._ended is None:
            try:
                code = self._process.wait(timeout=_FREE_WAIT)
            except subprocess.TimeoutExpired:
                self._process.kill()
                code = self._process.wait()
            self._ended = how_it_ended(code)
        return ComponentError(self.name, _FMI_CALLS.get(operation, operation), self._time,
                              f"the process hosting the FMU ended ({self._ended}); isolate = true kept the master running", None,
                              self._log)

    def _ask(self, operation: str, *arguments, limit: float | None = None):
        """Send a request and wait for its answer (``limit`` [s]: then kill the child)."""
        if self._ended is not None:
            raise self._died(operation)
        if self._connection is None:
            raise ComponentError(self.name, _FMI_CALLS.get(operation, operation), self._time, "not instantiated", None, self._log)
        if operation != "read":
            self._fresh = {}
        try:
            self._connection.send((operation, arguments))
            if limit is not None and not self._connection.poll(limit):
                self._process.kill()
                self._process.wait()
                self._ended = "killed"
                raise ComponentError(self.name, _FMI_CALLS.get(operation, operation), self._time,
                                     f"no answer within the per-step limit of {limit!r} s; the process hosting the FMU was killed",
                                     None, self._log)
            wait_briefly(self._connection)
            succeeded, value = self._connection.recv()
        except (EOFError, OSError):
            raise self._died(operation) from None
        if not succeeded:
            from cosim.fmi.isolated_host import decode_error

            error = decode_error(value)
            if isinstance(error, ComponentError):
                self._log = list(error.log)
            raise error
        return value

    def _tell(self, operation: str, *arguments) -> None:
        """Send a request the child does not answer (its error comes with the next answer)."""
        if self._ended is not None:
            raise self._died(operation)
        self._fresh = {}
        try:
            self._connection.send((operation, arguments))
        except (OSError, ValueError):
            raise self._died(operation) from None

    # -- the life cycle ---------------------------------------------------------------------------
    def instantiate(self) -> None:
        if self._process is None:
            self._start()
        self._ask("instantiate")

    def setup(self, start_time: float, stop_time: float) -> None:
        self._time = start_time
        self._ask("setup", start_time, stop_time)

    def setup_experiment(self, start_time: float, stop_time: float, tolerance: float | None = None) -> None:
        self._time = start_time
        self._ask("setup_experiment", start_time, stop_time, tolerance)

    def enter_initialization(self) -> None:
        self._ask("enter_initialization")

    def exit_initialization(self) -> None:
        self._ask("exit_initialization")

    def default_tolerance(self) -> float | None:
        return self._described.default_tolerance()

    def _handle(self, operation: str, names: list[str]) -> int:
        self._handles += 1
        self._ask(operation, self._handles, list(names))
        return self._handles

    def reader(self, names: list[str]) -> Callable[[], list]:
        number = self._handle("reader", names)
        return lambda: self._read(number)

    def text_reader(self, names: list[str]) -> Callable[[], list[str]]:
        number = self._handle("text_reader", names)
        return lambda: self._read(number)

    def _read(self, number: int) -> list:
        fresh = self._fresh.get(number)
        return list(fresh) if fresh is not None else self._ask("read", number)

    def writer(self, names: list[str]) -> Callable[[list], None]:
        number = self._handle("writer", names)
        # numpy floats as Python floats: the same value, a smaller pickle.
        return lambda values: self._tell("write", number, [float(v) if isinstance(v, float) else v for v in values])

    def set_string(self, name: str, value: str) -> None:
        self._ask("set_string", name, value)

    def set_binary(self, name: str, value: bytes) -> None:
        self._ask("set_binary", name, value)

    def do_step(self, time: float, step_size: float) -> int:
        return self.do_step_within(time, step_size, None)

    def do_step_within(self, time: float, step_size: float, limit: float | None) -> int:
        """:meth:`do_step`, the child killed when it has not answered within ``limit`` seconds."""
        self._time = time
        status, self._fresh = self._ask("do_step", time, step_size, limit=limit)
        return status

    def save_state(self):
        return self._ask("save_state")

    def restore_state(self, state) -> None:
        self._ask("restore_state", state)

    def discard_state(self, state) -> None:
        if self._ended is None and self._connection is not None:
            self._ask("discard_state", state)

    def terminate(self) -> None:
        self._ask("terminate")

    def log_messages(self) -> list[str]:
        if self._ended is None and self._connection is not None:
            try:
                self._log = self._ask("log_messages")
            except ComponentError:
                pass
        return list(self._log)

    def free(self) -> None:
        if self._process is None:
            return
        if self._ended is None:
            try:
                self._connection.send(("free", ()))
                if self._connection.poll(_FREE_WAIT):
                    self._connection.recv()
            except (EOFError, OSError):
                pass
        self._connection.close()
        try:
            self._process.wait(timeout=_FREE_WAIT)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._process = None
        self._connection = None
        if self._ended is None:
            self._ended = "freed"
