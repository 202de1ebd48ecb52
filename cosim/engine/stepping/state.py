"""The run state every stepping pass advances, and the contract a pass implements.

A pass is how a run moves from one communication point to the next: the general Python pass
(any coupling and rate, with a per-step time limit), the hoisted single-rate Gauss-Seidel
pass, the discard-retry pass and the compiled pass. They must give the same numbers bit for
bit, so they share one written interface: :class:`RunState` is everything a run is at a
communication point, and :class:`SteppingPass` says what a pass may read of it, what it must
update and what it raises. The :class:`~cosim.engine.master.Master` owns the life cycle (open,
instantiate, initialize, terminate, free) and hands each base step to its pass; a pass can be
driven without a Master (``tests/engine/test_pass_contract.py`` does).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

from cosim.engine.recorder import Recorder
from cosim.engine.stepping.ports import Port

__all__ = ["RunState", "SteppingPass", "rollback_problems"]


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
    coupling : str
        ``gauss-seidel`` or ``jacobi``.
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
    coupling: str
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
    notes: dict = field(default_factory=dict)
    """What a pass adds to the result's metadata (the iterative coupling's iterations per step)."""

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

    def record(self) -> None:
        """Append the row of the current sample: its time, then every published output; then
        raise a request to end the simulation that arrived during the step that reached it."""
        row = [self.time]
        for values in self.published.values():
            row.extend(values)
        self.recorder.record(row)
        if self.text_readers:
            self.text_rows.append([text for read in self.text_readers for text in read()])
        if self.terminating is not None:
            request, self.terminating = self.terminating, None
            raise request

    def finished_terminating(self, port: Port, request) -> bool:
        """Take ``request`` (a :class:`~cosim.errors.TerminationRequested`) as the end of the
        run after this base step when the FMU finished the step and the step is one base step
        of a single-rate run; False: raise it now (the run ends at the last complete point)."""
        if not (request.completed and self.finish_terminating_steps and port.multiple == 1):
            return False
        if self.terminating is None:
            self.terminating = request
        return True


class SteppingPass(ABC):
    """How a run advances from one communication point to the next.

    Every pass implements :meth:`advance` under one contract, so that each gives what the
    general Python pass gives, bit for bit.

    Attributes
    ----------
    block : int
        The most base steps the Master hands to one :meth:`advance` call of a long run: 1 for
        the Python passes (progress and Ctrl-C between any two steps), more for the compiled
        one (Python gets control back between blocks).
    """

    block: int = 1

    @abstractmethod
    def advance(self, state: RunState, count: int) -> None:
        """Advance ``state`` by ``count`` base steps, ``1 <= count <= state.steps - state.index``.

        May read: everything in ``state``; it must not change ``ports``' wiring, ``order``, the
        clock fields, ``recorder`` rows already written.

        Must update, for each base step from sample n to n + 1 that completes: the components
        due at that step are stepped in the coupling's order (Gauss-Seidel: ``order``, each
        from the newest published values; Jacobi: declaration order, all from the values at
        n), outputs visible at n + 1 go to ``published`` and those of a longer multi-rate step
        to ``pending``, each stepped port's ``last_end`` is its step's end sample, ``index``
        becomes n + 1 and the row of n + 1 is recorded (:meth:`RunState.record`, or filled
        in ``recorder`` directly). FMI warnings are appended to ``warnings``.

        Returns nothing.

        Raises
        ------
        ComponentError
            When a component fails or returns a non-finite Real (:class:`TerminationRequested`
            when it asks to end the simulation); ``index`` and the recorded rows then end at the
            last complete point, and ``published`` holds what the general pass holds there.
        """

    def inputs_changed(self) -> None:
        """Something outside the pass set a component's value (``Master.set``): forget any
        knowledge of what the FMUs hold. Passes without such knowledge do nothing."""
