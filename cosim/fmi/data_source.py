"""Recorded signals as a component: a result file (``.csv``, ``.npz``, ``.mat``: the formats
``run --output`` writes, or another tool's CSV with a ``time`` column first) whose columns are
outputs a system file wires like an FMU's.

A system names it as ``fmu = "data:FILE"`` (the path relative to the system file). Two String
parameters: ``interpolation`` (``previous``, the default: the last sample at or before the time,
as a sampled signal holds; or ``linear``) and ``after_end`` (``refuse``, the default: a run that
outlasts the data is refused before it starts; or ``hold``: the last values are held).

Its outputs at a communication point are the signals at that time; it has no inputs. In a
Gauss-Seidel order it steps after the components without direct feedthrough and before those
with it (:func:`cosim.system.wiring.derive_order`), so that both see it as they saw the
component that recorded it: a replayed run gives the recorded run's values bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from cosim.errors import ComponentError, SystemDescriptionError
from cosim.fmi.component import Component, VariableInfo
from cosim.result import load_result

__all__ = ["DATA_PREFIX", "INTERPOLATIONS", "AFTER_END", "DataSource"]

DATA_PREFIX = "data:"
INTERPOLATIONS = ("previous", "linear")
AFTER_END = ("refuse", "hold")
_PARAMETERS = {"interpolation": INTERPOLATIONS, "after_end": AFTER_END}


class DataSource(Component):
    """The signals of one result file, as a component.

    Parameters
    ----------
    name : str
        Instance name.
    path : Path
        The result file.

    Raises
    ------
    SystemDescriptionError
        For a file that cannot be read, with no signal, or a time column that does not increase.
    """

    is_data_source = True

    def __init__(self, name: str, path: Path) -> None:
        self.name, self.path = name, Path(path)
        try:
            recorded = load_result(self.path)
        except ValueError as error:
            raise SystemDescriptionError(str(error)) from None
        self._time = np.asarray(recorded.time, dtype=float)
        if not len(self._time) or not recorded.columns:
            raise SystemDescriptionError(f"{self.path}: no signal to replay (a time column and at least one more are needed)")
        falls = np.flatnonzero(np.diff(self._time) <= 0)
        if len(falls):
            k = int(falls[0]) + 1
            raise SystemDescriptionError(f"{self.path}: the time column must increase; row {k + 1} has t = {float(self._time[k])!r} s "
                                         f"after t = {float(self._time[k - 1])!r} s")
        self._signals = {key: np.asarray(values, dtype=float) for key, values in recorded.columns.items()}
        self.variables = {key: VariableInfo(key, i, "Real", "output", "continuous") for i, key in enumerate(self._signals)}
        for i, (key, choices) in enumerate(_PARAMETERS.items(), len(self.variables)):
            self.variables[key] = VariableInfo(key, i, "String", "parameter", "fixed", None, choices[0])
        self._settings = {key: choices[0] for key, choices in _PARAMETERS.items()}
        self._now = float(self._time[0])
        self._stop = None

    # -- structure -----------------------------------------------------------------------------
    def output_dependencies(self) -> dict[str, set[str] | None]:
        return {key: set() for key in self._signals}

    # -- life cycle ----------------------------------------------------------------------------
    def instantiate(self) -> None:
        pass

    def setup(self, start_time: float, stop_time: float) -> None:
        self._now, self._stop = float(start_time), float(stop_time)

    def exit_initialization(self) -> None:
        first, last = float(self._time[0]), float(self._time[-1])
        if self._now < first - 1e-12 * max(1.0, abs(first)):
            raise ComponentError(self.name, "exitInitializationMode", self._now,
                                 f"the run starts at {self._now!r} s, before the data of {self.path.name}, which starts at {first!r} s")
        if self._settings["after_end"] == "refuse" and self._stop > last + 1e-12 * max(1.0, abs(last)):
            raise ComponentError(self.name, "exitInitializationMode", self._now,
                                 f"the run lasts to {self._stop!r} s, the data of {self.path.name} ends at {last!r} s; "
                                 f'stop the run there, or set {self.name}.after_end = "hold" to hold its last values')

    def set_string(self, name: str, value: str) -> None:
        if name not in _PARAMETERS:
            raise SystemDescriptionError(f"{self.name}: {name} is not a text parameter of recorded data")
        if value not in _PARAMETERS[name]:
            raise SystemDescriptionError(f"{self.name}.{name} = {value!r}: one of {', '.join(_PARAMETERS[name])}")
        self._settings[name] = value

    def reader(self, names: list[str]) -> Callable[[], list]:
        signals = [self._signals[name] for name in names]
        return lambda: [self._value(signal) for signal in signals]

    def writer(self, names: list[str]) -> Callable[[list], None]:
        if names:
            raise SystemDescriptionError(f"{self.name}: recorded data has no inputs or numeric parameters ({', '.join(names)})")
        return lambda values: None

    def _value(self, signal: np.ndarray) -> float:
        time, now = self._time, self._now
        if self._settings["interpolation"] == "linear":
            return float(np.interp(now, time, signal))
        index = int(np.searchsorted(time, now + 1e-12 * max(1.0, abs(now)), side="right")) - 1
        return float(signal[max(index, 0)])

    def do_step(self, time: float, step_size: float) -> int:
        self._now = time + step_size
        return 0

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass

    @property
    def can_save_state(self) -> bool:
        return True

    def save_state(self):
        return self._now

    def restore_state(self, state) -> None:
        self._now = state
