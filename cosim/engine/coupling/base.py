"""The interface every coupling algorithm implements, written once.

A coupling says what one base step of a run is: which components step, in which order, from
which values. It is carried out by an executor (:mod:`cosim.engine.stepping`), which may be
the general Python one or a faster one that gives the same numbers; the coupling names the
faster executors it admits. Modelled on libcosim's algorithm interface (``cosim::algorithm``:
a ``do_step`` over the simulators it was given, the wiring the execution's), with the
difference that here the run state, not the algorithm, owns the published values, so that
every executor of one coupling starts and ends each step from the same place.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

from cosim.engine.stepping.state import Row, RunState

__all__ = ["Coupling", "publish_due"]


class Coupling(ABC):
    """One coupling algorithm over a run state.

    Class attributes
    ----------------
    name : str
        The name a system, an SSP annotation, ``--coupling`` and the Python API give it (the
        registry's key, :data:`cosim.engine.coupling.COUPLINGS`); empty for the algorithms
        over a coupling (the error estimate, step control), which options choose.
    loop_rule : str
        How the stepping order treats an algebraic loop (one of :data:`cosim.system.wiring.LOOP_RULES`): refuse
        it (no order exists), keep the loop's members in declaration order (each input from
        the step's start needs none), or make each loop one block.
    compiled_scheme : str or None
        The compiled executor's loop that carries this coupling out (``gauss-seidel``,
        ``jacobi``), or None: the Python executors only.
    hoistable : bool
        Whether a single-rate run of it without a time limit may be laid out once as a plan
        (:class:`cosim.engine.stepping.single_rate.HoistedExecutor`).
    sub_steps : bool
        Whether :meth:`sub_step` steps every component over an arbitrary interval (discard
        retries and the error estimate need it).
    python_reason : str or None
        Why the Python executor runs it, when only that one can (the result's ``stepping``).

    Attributes
    ----------
    block : int or None
        The base steps an executor should hand :meth:`advance` at once, when one step of the
        coupling can span several (None: the executor's own).
    columns : list of str
        Columns of its own, recorded after the outputs' (the error estimate's).
    """

    name: ClassVar[str] = ""
    loop_rule: ClassVar[str] = "refuse"
    compiled_scheme: ClassVar[str | None] = None
    hoistable: ClassVar[bool] = False
    sub_steps: ClassVar[bool] = False
    python_reason: ClassVar[str | None] = None

    block: int | None = None
    columns: list[str] = []

    @classmethod  # noqa: B027 (a hook: no checks by default)
    def check(cls, components: dict, multiples: dict[str, int], loops: list[list[str]]) -> None:
        """Refuse, before anything is instantiated, what this coupling cannot step (``loops``:
        the system's algebraic loops).

        Raises
        ------
        SystemDescriptionError
        """

    def __init__(self, state: RunState | None = None, loops: list[list[str]] | None = None) -> None:  # noqa: B027 (keeps nothing by default)
        """Made once per run, after the start values are settled (``state``) and before the
        first row is recorded; ``loops``: the system's algebraic loops. The explicit couplings
        keep nothing."""

    @abstractmethod
    def step(self, state: RunState, n: int, multiples: dict[str, int] | None = None) -> None:
        """One base step from sample ``n`` to ``n + 1``: step the components due, publish what is
        visible at ``n + 1``, keep longer multi-rate outputs in ``state.pending``, set each
        stepped port's ``last_end``. ``multiples`` replaces the ports' step multiples (step
        control's macro steps); the clock and the recording are the caller's.

        Raises
        ------
        ComponentError
            As :meth:`cosim.engine.stepping.state.Executor.advance` says.
        """

    def sub_step(self, state: RunState, start: float, length: float) -> None:
        """Step every component once over ``[start, start + length]`` (single-rate; see
        :attr:`sub_steps`), publishing its outputs; the clock and the ports' step ends are the
        caller's."""
        raise NotImplementedError(f"the {self.name} coupling does not step over an arbitrary interval")

    def advance(self, state: RunState, available: int) -> list[Row]:
        """Step from ``state.index`` by at least one and at most ``available`` base steps;
        returns the row of every sample reached, in order, for the executor to record. It does
        not move ``state.index`` (:meth:`RunState.record` does)."""
        n = state.index
        self.step(state, n)
        return [state.row(n + 1)]

    def start_row(self, state: RunState) -> Row:
        """The row of the start sample (with zeros in the coupling's own columns)."""
        return state.row(state.index, [0.0] * len(self.columns))

    def metadata(self) -> dict:
        """What the run's result metadata gains from this coupling (the iterative coupling's
        iterations per step, step control's rejections)."""
        return {}


def publish_due(state: RunState, n: int) -> None:
    """Publish the pending multi-rate outputs whose step ends at sample ``n + 1``."""
    pending, published = state.pending, state.published
    for name, (end, outputs) in list(pending.items()):
        if end == n + 1:
            published[name] = outputs
            del pending[name]
