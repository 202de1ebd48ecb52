"""The interface the master drives: one simulation unit with the FMI co-simulation life cycle.

The master talks to a component through :class:`Component` only, so it runs any FMU (Python
or not) and, in tests, mock components. Values move through *readers* and *writers* made once
per set of variables, so the hot loop does no name lookups and builds no ctypes arrays.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from cosim.errors import ComponentError, TerminationRequested

__all__ = ["VariableInfo", "Component", "reached"]


def reached(time: float, end: float) -> bool:
    """Whether an FMU's last successful ``time`` [s] is the step's ``end``, to round-off."""
    return time >= end - 1e-12 * max(1.0, abs(end))


@dataclass(frozen=True)
class VariableInfo:
    """What the master needs to know of one variable.

    Attributes
    ----------
    name : str
    value_reference : int
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``.
    causality : str
        ``parameter``, ``calculatedParameter``, ``input``, ``output``, ``local``, ``independent``.
    variability : str
    unit : str or None
    start : Any
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    unit: str | None = None
    start: Any = None


class Component(ABC):
    """One simulation unit, with the FMI co-simulation life cycle.

    Attributes
    ----------
    name : str
        Instance name.
    variables : dict of str to VariableInfo
        Every variable, by name (an FMI 3 array element by element: ``v[1]``, ``m[2,1]``).
    arrays : mapping of str to (tuple of int, list of str)
        FMI 3 arrays by name: their shape and their elements' names in storage order (row-major).
        Empty for components without arrays.
    structural : frozenset of str
        Structural parameters that fix an array's dimension; a start value may not change them.
    fmi3_types : mapping of str to str
        The FMI 3 type of each variable (``Float32``, ``Int8``, ``Binary``, ...), so connections
        check integer widths across FMI versions; empty where the groups of ``variables`` are all
        there is (FMI 2, mocks).
    """

    name: str
    variables: dict[str, VariableInfo]
    is_data_source: bool = False  # recorded signals (cosim.fmi.data_source), not an FMU
    arrays: Mapping[str, tuple[tuple[int, ...], list[str]]] = MappingProxyType({})
    structural: frozenset[str] = frozenset()
    fmi3_types: Mapping[str, str] = MappingProxyType({})

    @abstractmethod
    def output_dependencies(self) -> dict[str, set[str] | None]:
        """For each output, the inputs it depends on directly (None: unknown, assume all)."""

    @abstractmethod
    def instantiate(self) -> None: ...

    @abstractmethod
    def setup(self, start_time: float, stop_time: float) -> None:
        """Set up the experiment and enter initialization mode."""

    def setup_experiment(self, start_time: float, stop_time: float, tolerance: float | None = None) -> None:
        """The experiment's times [s] and relative tolerance, before any start value is set (FMI
        2's ``fmi2SetupExperiment``, which some tools' FMUs answer by resetting every variable to
        its default). Components without that call keep them for :meth:`enter_initialization`."""
        self._experiment = (start_time, stop_time, tolerance)

    def enter_initialization(self) -> None:
        """Enter initialization mode, after the start values are set (default: :meth:`setup`
        with the times :meth:`setup_experiment` kept)."""
        start_time, stop_time, _ = self._experiment
        self.setup(start_time, stop_time)

    def default_tolerance(self) -> float | None:
        """The relative tolerance the model description's default experiment gives, if any."""
        return None

    @abstractmethod
    def exit_initialization(self) -> None: ...

    @abstractmethod
    def reader(self, names: list[str]) -> Callable[[], list]:
        """A function returning the current values of ``names``, in that order."""

    @abstractmethod
    def writer(self, names: list[str]) -> Callable[[list], None]:
        """A function setting ``names`` to the values it is given, in that order."""

    def text_reader(self, names: list[str]) -> Callable[[], list[str]]:
        """A function returning the current values of the String (or FMI 3 Binary, as hex)
        outputs ``names`` as text, in that order; such outputs are recorded, never connected."""
        raise NotImplementedError(f"{self.name} has no text outputs")

    def set_string(self, name: str, value: str) -> None:
        """Set the String parameter or input ``name`` (start values only; strings are never connected)."""
        raise NotImplementedError(f"{self.name} takes no String values")

    def set_binary(self, name: str, value: bytes) -> None:
        """Set the FMI 3 Binary parameter or input ``name`` (start values only)."""
        raise NotImplementedError(f"{self.name} takes no Binary values")

    @abstractmethod
    def do_step(self, time: float, step_size: float) -> int:
        """Advance from ``time`` by ``step_size``; returns the FMI status (0 ok, 1 warning)."""

    @abstractmethod
    def terminate(self) -> None: ...

    @abstractmethod
    def free(self) -> None:
        """Release everything; safe to call twice and after any failure."""

    def log_messages(self) -> list[str]:
        """The component's own log, most recent last."""
        return []

    def capability(self, flag: str):
        """A co-simulation capability flag of the model description (``needsExecutionTool``,
        ``canHandleVariableCommunicationStepSize``, ``canBeInstantiatedOnlyOncePerProcess``),
        or ``identity``, what names the FMU for the once-per-process rule; None when unknown
        (then nothing is refused)."""
        return None

    def input_derivative_writer(self, names: list[str]) -> Callable[[list], None] | None:
        """A function setting the first time derivatives [unit/s] of the Real inputs ``names``
        for the next step, so that the FMU takes each input as a ramp over it (FMI 2's
        ``fmi2SetRealInputDerivatives``, for FMUs declaring ``canInterpolateInputs``); None when
        the component cannot."""
        return None

    @property
    def can_save_state(self) -> bool:
        """Whether :meth:`save_state` and :meth:`restore_state` work (FMI canGetAndSetFMUstate)."""
        return False

    def save_state(self):
        """A snapshot of the whole state, for :meth:`restore_state`."""
        raise NotImplementedError(f"{self.name} cannot save its state")

    def restore_state(self, state) -> None:
        """Go back to a :meth:`save_state` snapshot."""
        raise NotImplementedError(f"{self.name} cannot restore its state")

    def discard_state(self, state) -> None:  # noqa: B027 (a component that keeps snapshots in Python has none to free)
        """Release a snapshot."""

    # -- compiled stepping ------------------------------------------------------------------------
    def native_calls(self, outputs: list[str], inputs: list[str]):
        """The raw FMI entry points reading ``outputs`` and writing ``inputs``, as a
        :class:`cosim.fmi.native_calls.NativeCalls`, for the master's compiled pass; None
        when the component has none (then the master steps it from Python)."""
        return None

    def stepped_natively(self, time: float) -> None:
        """The compiled pass advanced (or stopped) this component at ``time`` [s]."""
        self._native_time = time

    def call_failed(self, call: str, status: int, step_end: float | None = None) -> ComponentError:
        """The error of an FMI ``call`` the compiled pass made, which returned ``status``
        (``step_end``: where that doStep was to end [s])."""
        return ComponentError(self.name, call, getattr(self, "_native_time", None), f"status {status}", status,
                              self.log_messages())

    def termination_requested(self, status: int, completed: bool = False) -> ComponentError:
        """What to raise for a doStep after which the FMU asked to end the simulation
        (``completed``: it finished that step first)."""
        return TerminationRequested(self.name, getattr(self, "_native_time", None), status, self.log_messages(), completed)
