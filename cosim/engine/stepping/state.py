"""The run state every executor advances, and the contract an executor implements.

A run moves from one communication point to the next by two objects: its **coupling**
(:class:`cosim.engine.coupling.base.Coupling`: Gauss-Seidel, Jacobi, the iterative coupling, and
the error estimate and step control over one of them), which says what a base step does, and
an **executor** (:class:`Executor`: the general Python one, the hoisted single-rate one, the
discard-retrying one, the compiled one), which carries the coupling's steps out. Executors of
one coupling must give the same numbers bit for bit, so they share one written interface:
:class:`RunState` is everything a run is at a communication point, and :class:`Executor` says
what an executor may read of it, what it must update and what it raises. The
:class:`~cosim.engine.master.Master` owns the life cycle (open, instantiate, initialize,
terminate, free) and hands each block of base steps to its executor; both can be driven
without a Master (``tests/engine/test_executor_contract.py`` does).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from cosim.engine.recorder import Recorder
from cosim.engine.stepping.ports import Port

__all__ = ["RunState", "Row", "Executor", "rollback_problems"]

Row = tuple[list, "list[str] | None"]
"""One recorded sample: time, the published outputs (and a coupling's own columns), then the text
values read at it (None without String or Binary outputs)."""


def rollback_problems(components: dict, multiples: dict[str, int], why_single_rate: str) -> list[str]:
    """What stops a pass that saves and restores every component's state in a single-rate run:
    components that cannot (``canGetAndSetFMUstate``), and step multiples (``why_single_rate``
    says what the pass does instead)."""
    problems = [f"{name} cannot save and restore its state (canGetAndSetFMUstate = false)"
                for name, component in components.items() if not component.can_save_state]
    return problems + [f"{name} has step_multiple {m} ({why_single_rate})" for name, m in multiples.items() if m != 1]


@dataclass
class RunState:
    """A run at a communication point: clock, wiring, published values and the result table.

    Attributes
    ----------
    ports : dict of str to Port
        Every component as the passes see it, in declaration order (the result's column order).
    order : list of str
        The Gauss-Seidel stepping order (Jacobi steps in declaration order).
    start, stop, step_size : float
        The time grid [s]: sample n is at ``start + n * step_size``, the last one at ``stop``.
    steps : int
        Base steps from start to stop (the last may be shorter).
    recorder : Recorder
        The result table; row n holds ``time_at(n)`` and the published outputs at sample n.
    warnings : list of str
        FMI warnings and other notes of the run, in order (the Master's list, shared).
    stop_on_warning : bool
        Whether an FMI Warning is a failure.
    step_timeout : float or None
        Per-step time limit of one doStep [s] (only the general pass honours it).
    index : int
        The current sample: every row up to it is recorded.
    published : dict of str to list
        Per component, the outputs visible now (in ``Port.outputs`` order).
    pending : dict of str to tuple of (int, list)
        Outputs of multi-rate steps not yet visible: the sample they appear at, and the values.
    text_readers : list of callable
        Readers of String and Binary outputs, recorded as text at every point (Python passes).
    text_rows : list of list of str
        The text values per recorded row.
    terminating : TerminationRequested or None
        A request to end the simulation from an FMU that finished the current base step: the
        pass completes the step for the others, records it, then raises this.
    finish_terminating_steps : bool
        Whether a pass may complete such a step (not within discard retries' sub-steps).
    """

    ports: dict[str, Port]
    order: list[str]
    start: float
    stop: float
    step_size: float
    steps: int
    recorder: Recorder
    warnings: list[str]
    stop_on_warning: bool = False
    step_timeout: float | None = None
    index: int = 0
    published: dict[str, list] = field(default_factory=dict)
    pending: dict[str, tuple[int, list]] = field(default_factory=dict)
    text_readers: list[Callable[[], list[str]]] = field(default_factory=list)
    text_rows: list[list[str]] = field(default_factory=list)
    terminating: Exception | None = None
    finish_terminating_steps: bool = True

    @property
    def declared(self) -> list[str]:
        """Instance names in declaration order."""
        return list(self.ports)

    def time_at(self, index: int) -> float:
        """Time of sample ``index`` [s]: ``start + index * step_size``, the stop time at the end."""
        return self.stop if index >= self.steps else self.start + index * self.step_size

    @property
    def time(self) -> float:
        """Time of the current sample [s]."""
        return self.time_at(self.index)

    def row(self, index: int, extra: Sequence[float] = ()) -> Row:
        """The row of sample ``index`` from the values published now: its time, every published
        output, then ``extra`` (a coupling's own columns); the text outputs read now."""
        values = [self.time_at(index)]
        for published in self.published.values():
            values.extend(published)
        values.extend(extra)
        return values, [text for read in self.text_readers for text in read()] if self.text_readers else None

    def append(self, row: Row) -> None:
        """Add ``row`` to the result table (the Master's first row, at the start)."""
        values, texts = row
        self.recorder.record(values)
        if texts is not None:
            self.text_rows.append(texts)

    def record(self, rows: Sequence[Row]) -> None:
        """Move the clock on by one sample per row and record each; then raise a request to end
        the simulation that arrived during the steps that reached them."""
        for row in rows:
            self.index += 1
            self.append(row)
        if self.terminating is not None:
            request, self.terminating = self.terminating, None
            raise request

    def complete_step(self) -> None:
        """The base step to the next sample is done: record the values published now as its row."""
        self.record((self.row(self.index + 1),))

    def finished_terminating(self, port: Port, request) -> bool:
        """Take ``request`` (a :class:`~cosim.errors.TerminationRequested`) as the end of the
        run after this base step when the FMU finished the step and the step is one base step
        of a single-rate run; False: raise it now (the run ends at the last complete point)."""
        if not (request.completed and self.finish_terminating_steps and port.multiple == 1):
            return False
        if self.terminating is None:
            self.terminating = request
        return True


class Executor(ABC):
    """How a run's coupling is carried out, from one communication point to the next.

    Every executor implements :meth:`advance` under one contract, so that each gives what the
    general Python executor gives for the same coupling, bit for bit; an executor that cannot
    carry a coupling out refuses it by name when it is chosen
    (:mod:`cosim.engine.stepping.selection`).

    Attributes
    ----------
    block : int
        The most base steps the Master hands to one :meth:`advance` call of a long run: 1 for
        the Python executors (progress and Ctrl-C between any two steps), more for the
        compiled one (Python gets control back between blocks) and for a coupling whose steps
        span several base steps (step control).
    """

    block: int = 1

    @abstractmethod
    def advance(self, state: RunState, count: int) -> None:
        """Advance ``state`` by exactly ``count`` base steps, ``1 <= count <= state.steps - state.index``.

        May read: everything in ``state``; it must not change ``ports`` (wiring, multiples),
        ``order``, the clock fields, ``recorder`` rows already written.

        Must update, for each base step from sample n to n + 1 that completes: the components
        due at that step are stepped as the coupling says (Gauss-Seidel: ``order``, each from
        the newest published values; Jacobi: declaration order, all from the values at n),
        outputs visible at n + 1 go to ``published`` and those of a longer multi-rate step to
        ``pending``, each stepped port's ``last_end`` is its step's end sample, and the row of
        n + 1 is recorded through the run state (:meth:`RunState.record`, which moves
        ``index`` on, or filled in ``recorder`` directly by the compiled executor). FMI
        warnings are appended to ``warnings``.

        Returns nothing.

        Raises
        ------
        ComponentError
            When a component fails or returns a non-finite Real (:class:`TerminationRequested`
            when it asks to end the simulation); ``index`` and the recorded rows then end at the
            last complete point, and ``published`` holds what the general executor holds there.
        """

    def inputs_changed(self) -> None:  # noqa: B027 (a hook: nothing to forget by default)
        """Something outside the executor set a component's value (``Master.set``): forget any
        knowledge of what the FMUs hold. Executors without such knowledge do nothing."""
