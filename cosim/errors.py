"""Typed errors of the co-simulation side, each refining the built-in it subclasses.

Catch ``CosimError`` for everything, or the built-in (``ValueError`` for bad input,
``RuntimeError`` for a failed run) where the caller does not know this package.
"""

from __future__ import annotations

__all__ = ["TerminationRequested", "did_you_mean", "CosimError", "SystemDescriptionError", "ConnectionCheckError", "ComponentError", "StepFailedError"]


def did_you_mean(name: str, known) -> str:
    """`` (did you mean 'x'?)`` for the closest known name, or an empty string."""
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


class CosimError(Exception):
    """Base of every error raised by the master and its helpers."""


class SystemDescriptionError(CosimError, ValueError):
    """A system file, a start value or an option is invalid.

    Attributes
    ----------
    problems : list of str
        Every problem found, one sentence each (the message joins them).
    """

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class ConnectionCheckError(SystemDescriptionError):
    """Connections that do not type-check (all of them reported at once)."""


class ComponentError(CosimError, RuntimeError):
    """An FMU call failed or returned a bad value.

    Attributes
    ----------
    instance : str
        The component.
    call : str
        The FMI function (``doStep``, ``exitInitializationMode`` ...).
    time : float
        Simulation time of the failure [s].
    status : int or None
        FMI status (1 warning, 2 discard, 3 error, 4 fatal) when the FMU returned one.
    log : list of str
        The FMU's own log messages, most recent last.
    """

    def __init__(self, instance: str, call: str, time: float, detail: str, status: int | None = None,
                 log: list[str] | None = None) -> None:
        self.instance, self.call, self.time, self.status, self.detail = instance, call, time, status, detail
        self.log = list(log or [])
        message = f"{instance}: {call} failed at t = {time!r} s: {detail}"
        if self.log:
            message += "\n  FMU log: " + "\n  FMU log: ".join(self.log[-5:])
        super().__init__(message)

    def refusal(self) -> str | None:
        """When the run never started because an FMU could not be used or refused its start
        values (bad input, not a failed simulation): what to tell the user; else None."""
        if self.call == "load binary":
            # No binary for this platform, or one that does not load here: an unusable FMU.
            return f"{self.instance}: {self.detail}"
        if self.call in _INITIALIZATION_CALLS:
            # The FMU's own reason is its last error-level message (pythonfmu adds a generic fatal one).
            reasons = [line for line in self.log if line.startswith("[error]")] or self.log
            log = f": {reasons[-1]}" if reasons else ""
            return f"{self.instance} refused its start values in {self.call}{log}"
        return None


class TerminationRequested(ComponentError):
    """An FMU asked to end the simulation (FMI 2: ``fmi2Discard`` with ``fmi2Terminated`` true;
    FMI 3: ``terminateSimulation``). Not a failure: :meth:`cosim.engine.master.Master.run`
    ends the run at the last communication point every component completed. ``completed``: the
    FMU finished the step before asking (its last successful time is the step's end), so the
    step's values are recorded too."""

    def __init__(self, instance: str, time: float, status: int | None = None, log: list[str] | None = None,
                 completed: bool = False) -> None:
        super().__init__(instance, "doStep", time, "the FMU asked to end the simulation", status, log)
        self.completed = completed


class StepFailedError(ComponentError):
    """A run stopped early; ``result`` holds the samples up to the last good communication point."""

    def __init__(self, cause: ComponentError, result) -> None:
        super().__init__(cause.instance, cause.call, cause.time, cause.detail, cause.status, cause.log)
        self.result = result


_INITIALIZATION_CALLS = ("instantiate", "set", "setString", "setupExperiment", "enterInitializationMode",
                         "exitInitializationMode")
