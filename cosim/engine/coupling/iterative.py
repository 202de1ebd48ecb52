"""The iterative coupling: Gauss-Seidel, with each algebraic loop solved by iteration at every step.

Components that feed each other through direct feedthrough (an algebraic loop) have no
Gauss-Seidel order; Jacobi breaks the loop with a step of delay. Here the loop's members are
stepped together, from the loop's outputs guessed for the step's end, then rolled back
(``fmi2GetFMUstate`` / ``fmi2SetFMUstate``, FMI 3 the same) and stepped again from the outputs
they gave, until the outputs they are stepped with and the outputs they give agree to a
tolerance. The guess is relaxed with Aitken's dynamic factor (Irons and Tuck; the usual choice
of partitioned solvers, e.g. Kuettler and Wall 2008), started at 1. Every other component steps
once, in the Gauss-Seidel order, so a system without loops gives the Gauss-Seidel numbers bit for
bit. The start values of a loop are settled by the same iteration. Single-rate only.

A loop member that can interpolate its inputs (FMI 2 ``canInterpolateInputs``) is given each
Real input as a ramp over the step, from its value at the step's start to the iterated value at
its end (``fmi2SetRealInputDerivatives``), which makes the converged step a trapezoidal rule in
the coupling: second order in the step, where holding the end value is first order. The
others hold the end value over the step.

Iterations per step go to the result's ``metadata["iterations"]`` (one count per step: the
most any loop took; 1 for a step of a loop-free system).
"""

from __future__ import annotations

import math

import numpy as np

from cosim.engine.coupling.base import Coupling
from cosim.engine.stepping.calls import do_step
from cosim.engine.stepping.checkpoint import Checkpoint
from cosim.engine.stepping.ports import input_values
from cosim.engine.stepping.state import RunState
from cosim.errors import ComponentError, SystemDescriptionError

__all__ = ["Iterative", "LoopSettings"]


class LoopSettings:
    """How a loop is iterated.

    Attributes
    ----------
    tolerance : float
        Converged when every output changes by at most ``tolerance * (1 + |value|)`` between
        two iterations.
    max_iterations : int
        Past this many the step fails, naming the loop and the largest change.
    relaxation : str
        ``aitken`` (default) or ``none`` (plain fixed point: each guess is the last outputs).
    """

    def __init__(self, tolerance: float = 1e-10, max_iterations: int = 50, relaxation: str = "aitken") -> None:
        if not (tolerance > 0 and math.isfinite(tolerance)):
            raise SystemDescriptionError(f"loop tolerance = {tolerance!r}: must be a finite number > 0")
        if relaxation not in ("aitken", "none"):
            raise SystemDescriptionError(f"loop relaxation = {relaxation!r}: expected aitken or none")
        self.tolerance, self.max_iterations, self.relaxation = tolerance, max_iterations, relaxation


class Iterative(Coupling):
    """Gauss-Seidel with each loop iterated to agreement (see the module)."""

    name = "iterative"
    loop_rule = "blocks"
    python_reason = "the iterative coupling (loops stepped again until they agree)"

    @classmethod
    def check(cls, components: dict, multiples: dict[str, int], loops: list[list[str]]) -> None:
        """Refuse what the iterative coupling cannot do: roll back a loop member that cannot save
        its state, or step a multi-rate system.

        Raises
        ------
        SystemDescriptionError
        """
        problems = [f"{name} (in the loop {', '.join(loop)}) cannot save and restore its state (canGetAndSetFMUstate = false), "
                    f"so the loop cannot be stepped again" for loop in loops for name in loop if not components[name].can_save_state]
        problems += [f"{name} has step_multiple {m}: the iterative coupling is single-rate" for name, m in multiples.items() if m != 1]
        if problems:
            raise SystemDescriptionError(["the iterative coupling: " + p for p in problems])

    def __init__(self, state: RunState, loops: list[list[str]], settings: LoopSettings | None = None) -> None:
        self.settings = settings or LoopSettings()
        self.loops = [list(loop) for loop in loops]
        # The stepping order as blocks: each loop once, where its first member stands.
        self.blocks: list[list[str]] = []
        placed: set[str] = set()
        for name in state.order:
            if name not in placed:
                block = next((loop for loop in self.loops if name in loop), [name])
                self.blocks.append(block)
                placed.update(block)
        self._ramp_cache: dict[str, tuple | None] = {}
        self.iterations: list[int] = []
        if self.loops:
            self._settle(state)

    # -- the start values ---------------------------------------------------------------------------
    def _settle(self, state: RunState) -> None:
        """Make the start values of every loop agree (and those after it see them)."""
        published = state.published
        for block in self.blocks:
            if block in self.loops:
                for _ in range(self.settings.max_iterations):
                    before = {name: list(published[name]) for name in block}
                    for name in block:
                        port = state.ports[name]
                        port.write(input_values(port, published))
                        published[name] = port.read()
                    if self._change(before, published, block) <= 0.0:
                        break
            else:
                port = state.ports[block[0]]
                if port.inputs:
                    port.write(input_values(port, published))
                    published[block[0]] = port.read()

    @staticmethod
    def _change(before: dict, after: dict, names: list[str]) -> float:
        """The largest change of an output relative to ``1 + |value|``; 0 when none moved."""
        largest = 0.0
        for name in names:
            for old, new in zip(before[name], after[name]):
                largest = max(largest, abs(float(new) - float(old)) / (1.0 + abs(float(new))))
        return largest

    def metadata(self) -> dict:
        return {"iterations": list(self.iterations)}

    # -- the steps ---------------------------------------------------------------------------------
    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        start, end = state.time_at(n), state.time_at(n + 1)
        most = 1
        at_start = {name: list(values) for name, values in state.published.items()}
        for block in self.blocks:
            if block in self.loops:
                most = max(most, self._solve_loop(state, block, n, start, end - start, at_start))
            else:
                name = block[0]
                state.published[name] = do_step(state, name, state.ports[name], start, end - start, state.published)
                state.ports[name].last_end = n + 1
        self.iterations.append(most)

    @staticmethod
    def _torn(state: RunState, loop: list[str]) -> dict[str, list[int]]:
        """Per member, the positions of its Real outputs that a member stepped before it (or
        itself) reads: the values a sweep through the loop has to guess."""
        ports = state.ports
        torn: dict[str, set[int]] = {name: set() for name in loop}
        for i, reader in enumerate(loop):
            for source, index, *_ in ports[reader].sources:
                if source in torn and loop.index(source) >= i and index in ports[source].real_positions:
                    torn[source].add(index)
        return {name: sorted(positions) for name, positions in torn.items()}

    def _ramps(self, state: RunState, name: str):
        """(writer of input derivatives, positions of the Real inputs) of loop member ``name``,
        or None when it cannot interpolate its inputs; made once per member."""
        cache = self._ramp_cache
        if name not in cache:
            port = state.ports[name]
            component = port.component
            positions = [i for i, variable in enumerate(port.inputs) if component.variables[variable].type == "Real"]
            writer = component.input_derivative_writer([port.inputs[i] for i in positions]) if positions else None
            cache[name] = (writer, positions) if writer is not None else None
        return cache[name]

    def _solve_loop(self, state: RunState, loop: list[str], n: int, start: float, length: float, at_start: dict[str, list]) -> int:
        """Step ``loop`` from ``start`` (sample ``n``) until its outputs agree; returns the iterations taken.

        Each iteration is a Gauss-Seidel sweep through the members in order: a member takes the
        outputs of the members before it from this sweep, and the outputs of itself and those
        after it (the torn values) from the guess; the sweep's new torn values are compared with
        the guess and relaxed into the next one."""
        ports, published = state.ports, state.published
        torn = self._torn(state, loop)
        settings = self.settings
        with Checkpoint({name: ports[name].component for name in loop}) as saved:
            current = {name: list(published[name]) for name in loop}  # the outputs at the step's start: the first guess
            guess = np.array([float(current[name][i]) for name in loop for i in torn[name]])
            omega, last_residual, change = 1.0, None, math.inf
            for iteration in range(1, settings.max_iterations + 1):
                if iteration > 1:
                    saved.restore()
                position = 0
                for name in loop:
                    for i in torn[name]:
                        current[name][i] = float(guess[position])
                        position += 1
                values = {**published, **current}
                for name in loop:
                    ramps = self._ramps(state, name)
                    if ramps is None:
                        values[name] = do_step(state, name, ports[name], start, length, values)
                        continue
                    writer, positions = ramps
                    ends, begins = input_values(ports[name], values), input_values(ports[name], at_start)
                    slopes = [(ends[i] - begins[i]) / length for i in positions]
                    values[name] = do_step(state, name, ports[name], start, length, at_start, lambda w=writer, s=slopes: w(s))
                given = np.array([float(values[name][i]) for name in loop for i in torn[name]])
                residual = given - guess
                change = float(np.max(np.abs(residual) / (1.0 + np.abs(given)))) if residual.size else 0.0
                if change <= settings.tolerance:
                    for name in loop:
                        published[name] = values[name]
                        ports[name].last_end = n + 1
                    return iteration
                if settings.relaxation == "aitken" and last_residual is not None:
                    difference = residual - last_residual
                    squared = float(difference @ difference)
                    if squared > 0.0:
                        omega = -omega * float(last_residual @ difference) / squared
                last_residual = residual
                guess = guess + (omega if settings.relaxation == "aitken" else 1.0) * residual
                current = {name: list(values[name]) for name in loop}
            raise ComponentError(loop[0], "doStep", start,
                                 f"the algebraic loop {', '.join(loop)} did not converge in {settings.max_iterations} iterations "
                                 f"(largest relative change {change:.3g}, tolerance {settings.tolerance:g})", None, [])
