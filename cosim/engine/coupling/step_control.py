"""Step control (``--step-control TOL``): the macro step adapted to a tolerance on the coupling
error, between the experiment's step and ``max_multiple`` times it.

The run lives on the experiment's step h, its base grid. Each macro step is m base steps long
(m a power of two, at a sample divisible by m): the components that can vary their
communication step (``canHandleVariableCommunicationStepSize``) take it in one step of m h, as
multi-rate components do (:meth:`Coupling.step <cosim.engine.coupling.base.Coupling.step>`); a component that cannot, a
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
varying components (``macro_multiples``: the multiple of each). Rows are recorded at every base
sample, as in any run. It needs every component to save and restore its state, in the Python
executor.

A macro step never crosses the end of the steps an executor asked for: handed the whole run in
blocks of :attr:`StepControlled.block` base steps (a power of two no shorter than the longest
macro step), it makes the same steps as in one call, since a macro step of m starts at a sample
divisible by m and so ends at or before the next multiple of the block; ``Master.step`` (one
base step) makes base steps. A request to end the simulation ends it at the last accepted
point.
"""

from __future__ import annotations

import math

from cosim.engine.coupling.base import Coupling
from cosim.engine.stepping.checkpoint import Checkpoint, published_copy, restore_published
from cosim.engine.stepping.state import Row, RunState, rollback_problems
from cosim.errors import SystemDescriptionError

__all__ = ["StepControl", "StepControlled"]

# Base steps per executor call: a power of two, so that no macro step crosses a call (see the module).
_BLOCK = 512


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


class StepControlled(Coupling):
    """The macro step of ``inner`` (Gauss-Seidel or Jacobi) adapted to the tolerance (see the module)."""

    python_reason = "step control (each macro step made whole and as two halves)"

    @classmethod
    def check(cls, components: dict, multiples: dict[str, int], inner: type[Coupling]) -> list[str]:
        """The components whose step may vary; refuses what step control cannot do over ``inner``.

        Raises
        ------
        SystemDescriptionError
        """
        problems = rollback_problems(components, multiples, "step control chooses the multiples")
        if not inner.sub_steps:
            problems.append(f"the {inner.name} coupling (control a Gauss-Seidel or Jacobi run)")
        varying = [name for name, c in components.items() if c.capability("canHandleVariableCommunicationStepSize") is not False]
        if not varying:
            problems.append("no component can vary its communication step (canHandleVariableCommunicationStepSize)")
        if problems:
            raise SystemDescriptionError(["--step-control: " + p for p in problems])
        return varying

    def __init__(self, inner: Coupling, state: RunState, control: StepControl, varying: list[str]) -> None:
        self.inner, self.control, self.varying = inner, control, set(varying)
        self.block = max(_BLOCK, control.max_multiple)
        self.rejected: list[dict] = []
        self.multiples: list[int] = []
        self._multiple = 1  # the next macro step's, in base steps
        state.finish_terminating_steps = False  # a tried macro step is not the step a row records

    def metadata(self) -> dict:
        return {"rejected_steps": list(self.rejected), "macro_multiples": list(self.multiples)}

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

    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        self.inner.step(state, n, multiples)

    def _steps(self, state: RunState, n: int, count: int, m: int) -> list[Row]:
        """Base steps n .. n + count with the varying components at multiple ``m``; the rows."""
        multiples = {name: m if name in self.varying else port.multiple for name, port in state.ports.items()}
        rows = []
        for k in range(n, n + count):
            self.inner.step(state, k, multiples)
            rows.append(state.row(k + 1))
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

    def advance(self, state: RunState, available: int) -> list[Row]:
        """One accepted macro step from ``state.index``, at most ``available`` base steps long
        (rejected tries are made again shorter); its rows."""
        n = state.index
        limit, m = n + available, self._multiple
        while True:
            # The longest power of two that starts here (n divisible by it) and fits before the limit.
            while m > 1 and (n % m or n + m > limit):
                m //= 2
            if m == 1:
                rows = self._steps(state, n, 1, 1)
                self.multiples.append(1)
                self._multiple = 2
                return rows
            saved = self._save(state)
            self._steps(state, n, m, m)
            whole = published_copy(state)
            self._restore(state, saved)
            rows = self._steps(state, n, m, m // 2)
            error, where = self._error(state, whole, state.published)
            if error <= 1.0:
                saved[0].discard()
                self.multiples.extend([m // 2] * 2)
                grow = 2.0 if error == 0.0 else min(2.0, 0.9 / math.sqrt(error))
                self._multiple = min(self.control.max_multiple, max(1, 2 ** int(math.floor(math.log2(max(1.0, m * grow))))))
                return rows
            self._restore(state, saved)
            saved[0].discard()
            self.rejected.append({"time": state.time_at(n), "step": state.time_at(n + m) - state.time_at(n),
                                  "error": error * self.control.tolerance, "output": where,
                                  "why": f"{where} differs by {error:.3g} times the tolerance between the whole step and its halves"})
            m //= 2
