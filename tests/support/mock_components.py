"""Mock components for master tests: exact, transparent behaviour, no FMI."""

from __future__ import annotations

from cosim.errors import ComponentError
from cosim.fmi.component import Component, VariableInfo


class MockComponent(Component):
    """A component whose outputs are Python functions of its time and inputs.

    Parameters
    ----------
    name : str
    inputs : list of str
    outputs : dict of str to callable(time, inputs) -> float
        Each output's value after a step, from the component's time and current inputs.
    feedthrough : bool
        Whether the outputs depend on the inputs of the same instant (read live) or are
        frozen at the end of each step.
    fail_at : float, optional
        ``do_step`` from this time raises a ComponentError (status 3).
    units : dict, optional
        Units of variables.
    """

    def __init__(self, name, inputs=(), outputs=None, feedthrough=False, fail_at=None, units=None, types=None,
                 status_at=None, sleep_at=None, max_step=None):
        self.name = name
        self.inputs = {n: 0.0 for n in inputs}
        self.functions = outputs or {}
        self.feedthrough = feedthrough
        self.fail_at = fail_at
        self.status_at = status_at or {}  # time -> FMI status returned by do_step from then on
        self.sleep_at = sleep_at
        self.max_step = max_step  # larger steps are discarded (status 2)
        self.time = 0.0
        self.frozen = {n: 0.0 for n in self.functions}
        units, types = units or {}, types or {}
        self.variables = {}
        for i, n in enumerate([*self.inputs, *self.functions]):
            causality = "input" if n in self.inputs else "output"
            self.variables[n] = VariableInfo(n, i, types.get(n, "Real"), causality, "continuous", units.get(n))
        self.variables["gain"] = VariableInfo("gain", len(self.variables), "Real", "parameter", "fixed")
        self.gain = 1.0
        self.steps: list[tuple[float, float, dict]] = []  # (time, step, inputs at the call)
        self.instantiated = self.freed = self.terminated = False

    def output_dependencies(self):
        return {n: (set(self.inputs) if self.feedthrough else set()) for n in self.functions}

    def instantiate(self):
        self.instantiated = True

    def setup(self, start_time, stop_time):
        self.time = start_time

    def exit_initialization(self):
        self._freeze()

    def _freeze(self):
        self.frozen = {n: f(self.time, self.inputs) * self.gain for n, f in self.functions.items()}

    def reader(self, names):
        def read():
            if self.feedthrough:
                self._freeze()
            return [self.inputs[n] if n in self.inputs else (self.gain if n == "gain" else self.frozen[n]) for n in names]
        return read

    def writer(self, names):
        def write(values):
            for n, v in zip(names, values):
                if n == "gain":
                    self.gain = v
                else:
                    self.inputs[n] = v
        return write

    def set_string(self, name, value):
        raise AssertionError("no strings here")

    def do_step(self, time, step_size):
        if self.fail_at is not None and time >= self.fail_at - 1e-12:
            raise ComponentError(self.name, "doStep", time, "status 3", 3, ["[error] mock failure"])
        if self.max_step is not None and step_size > self.max_step + 1e-15:
            raise ComponentError(self.name, "doStep", time, "status 2", 2, ["[discard] step too long"])
        if self.sleep_at is not None and time >= self.sleep_at - 1e-12:
            import time as clock
            clock.sleep(30)
        self.steps.append((time, step_size, dict(self.inputs)))
        self.time = time + step_size
        self._freeze()
        status = 0
        for when, value in self.status_at.items():
            if time >= when - 1e-12:
                status = value
        return status

    @property
    def can_save_state(self):
        return True

    def save_state(self):
        return (self.time, dict(self.inputs), dict(self.frozen), len(self.steps), self.gain)

    def restore_state(self, state):
        self.time, inputs, frozen, count, self.gain = state
        self.inputs, self.frozen = dict(inputs), dict(frozen)
        del self.steps[count:]

    def terminate(self):
        self.terminated = True

    def free(self):
        self.freed = True


def clock(name="clock", **kw):
    """No inputs; output ``y`` = its own time at the end of each step."""
    return MockComponent(name, outputs={"y": lambda t, u: t}, **kw)


def gain(name, **kw):
    """Feedthrough ``y = u``."""
    return MockComponent(name, inputs=["u"], outputs={"y": lambda t, u: u["u"]}, feedthrough=True, **kw)


def integrator(name, **kw):
    """No feedthrough: ``y`` = time at its step end, records its inputs (a plant-like unit)."""
    return MockComponent(name, inputs=["u"], outputs={"y": lambda t, u: t}, **kw)
