"""Step control (``--step-control TOL``): the macro step adapted to a tolerance on the coupling
error, between the experiment's step and ``max_multiple`` times it.

The run lives on the experiment's step h, its base grid. Each macro step is m base steps long
(m a power of two, at a sample divisible by m): the components that can vary their
communication step (``canHandleVariableCommunicationStepSize``) take it in one step of m h, as
multi-rate components do (:mod:`cosim.engine.stepping.general`); a component that cannot, a
fixed-rate sampled controller, keeps stepping every h. The macro step is made twice from the
same saved state: once whole, and once as two halves of m/2 base steps. The coupling is first
order (inputs held over each step), so the local error of the halves is about the difference of
the two, and each output is measured by it:

    error = max over Real outputs of |y_whole - y_halves| / (TOL (1 + |y_halves|))

Error <= 1 accepts the halves (the run continues from them) and the next macro step is m times
min(2, 0.9 / sqrt(error)), rounded down to a power of two (the local error grows as the square
of the step); error > 1 rejects it, restores the saved state and halves m. At m = 1 the step is
taken as it is. Every rejection goes to ``metadata["rejected_steps"]`` (time, step, error, the
output that decided), and ``metadata["macro_steps"]`` counts the accepted macro steps of the
varying components (``macro_multiples``: the multiple of each). Rows are recorded at every base sample, as in any run. It needs every
component to save and restore its state, in the Python pass.
"""

from __future__ import annotations

import math

from cosim.engine.stepping.checkpoint import Checkpoint, published_copy, restore_published
from cosim.engine.stepping.general import iterate
from cosim.engine.stepping.state import RunState, SteppingPass, rollback_problems
from cosim.errors import SystemDescriptionError

__all__ = ["AdaptivePass", "StepControl", "check_step_control"]


class StepControl:
    """What step control is asked.

    Attributes
    ----------
    tolerance : float
        Local coupling error allowed, relative to ``1 + |value|`` of each output [1].
    max_multiple : int
        The longest macro step, in experiment steps (a power of two).
    """

    def __init__(self, tolerance: float, max_multiple: int = 64) -> None:
        if not (tolerance > 0 and math.isfinite(tolerance)):
            raise SystemDescriptionError(f"--step-control {tolerance!r}: the tolerance must be a finite number > 0")
        if max_multiple < 1 or max_multiple & (max_multiple - 1):
            raise SystemDescriptionError(f"--step-max-multiple {max_multiple}: must be a power of two >= 1")
        self.tolerance, self.max_multiple = tolerance, max_multiple


def check_step_control(components: dict, multiples: dict[str, int], coupling: str) -> list[str]:
    """The components whose step may vary; refuses what step control cannot do.

    Raises
    ------
    SystemDescriptionError
    """
    problems = rollback_problems(components, multiples, "step control chooses the multiples")
    if coupling == "iterative":
        problems.append("the iterative coupling (control a Gauss-Seidel or Jacobi run)")
    varying = [name for name, c in components.items() if c.capability("canHandleVariableCommunicationStepSize") is not False]
    if not varying:
        problems.append("no component can vary its communication step (canHandleVariableCommunicationStepSize)")
    if problems:
        raise SystemDescriptionError(["--step-control: " + p for p in problems])
    return varying


class AdaptivePass(SteppingPass):
    """The macro step adapted to the tolerance (see the module); one :meth:`advance` runs to the stop."""

    def __init__(self, state: RunState, control: StepControl, varying: list[str]) -> None:
        self.control, self.varying = control, list(varying)
        self.block = max(1, state.steps)
        self.rejected: list[dict] = []
        self.multiples: list[int] = []
        state.notes["rejected_steps"] = self.rejected
        state.notes["macro_multiples"] = self.multiples

    def _set_multiple(self, state: RunState, m: int) -> None:
        for name in self.varying:
            state.ports[name].multiple = m

    def _save(self, state: RunState):
        return (Checkpoint({name: port.component for name, port in state.ports.items()}), published_copy(state),
                dict(state.pending), {name: port.last_end for name, port in state.ports.items()})

    def _restore(self, state: RunState, saved) -> None:
        checkpoint, published, pending, last_ends = saved
        checkpoint.restore()
        for name, port in state.ports.items():
            port.last_end = last_ends[name]
        restore_published(state, published)
        state.pending.clear()
        state.pending.update(pending)

    def _steps(self, state: RunState, n: int, count: int, m: int) -> list[list]:
        """Base steps n .. n + count with the varying components at multiple ``m``; the rows."""
        self._set_multiple(state, m)
        rows = []
        for k in range(n, n + count):
            iterate(state, k)
            rows.append([state.time_at(k + 1), *[v for values in state.published.values() for v in values]])
        return rows

    def _error(self, state: RunState, whole: dict, halves: dict) -> tuple[float, str]:
        worst, where = 0.0, ""
        for name, port in state.ports.items():
            for i in port.real_positions:
                a, b = float(whole[name][i]), float(halves[name][i])
                error = abs(a - b) / (self.control.tolerance * (1.0 + abs(b)))
                if error > worst:
                    worst, where = error, f"{name}.{port.outputs[i]}"
        return worst, where

    def advance(self, state: RunState, count: int) -> None:
        final, m = state.steps, 1
        while state.index < final:
            n = state.index
            # The longest power of two that starts here (n divisible by it) and fits before the stop.
            while m > 1 and (n % m or n + m > final):
                m //= 2
            if m == 1:
                rows = self._steps(state, n, 1, 1)
                self._accept(state, rows, 1)
                m = 2
                continue
            saved = self._save(state)
            self._steps(state, n, m, m)
            whole = published_copy(state)
            self._restore(state, saved)
            rows = self._steps(state, n, m, m // 2)
            error, where = self._error(state, whole, state.published)
            if error <= 1.0:
                saved[0].discard()
                self._accept(state, rows, m // 2, pieces=2)
                grow = 2.0 if error == 0.0 else min(2.0, 0.9 / math.sqrt(error))
                m = min(self.control.max_multiple, max(1, 2 ** int(math.floor(math.log2(max(1.0, m * grow))))))
            else:
                self._restore(state, saved)
                saved[0].discard()
                self.rejected.append({"time": state.time_at(n), "step": state.time_at(n + m) - state.time_at(n),
                                      "error": error * self.control.tolerance, "output": where,
                                      "why": f"{where} differs by {error:.3g} times the tolerance between the whole step and its halves"})
                m //= 2
        self._set_multiple(state, 1)

    def _accept(self, state: RunState, rows: list[list], m: int, pieces: int = 1) -> None:
        for row in rows:
            state.recorder.record(row)
        state.index += len(rows)
        self.multiples.extend([m] * pieces)

