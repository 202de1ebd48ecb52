"""Ground surface over time: height and compliance, switched by liftoffs or by time.

The ground is a massless linear spring at height ``y_g`` with compliance ``c_g = 1/k_g`` (0 is
rigid). A :class:`GroundSchedule` is the immutable description (an initial surface and a list of
changes); a :class:`GroundModel` plays it: it is fed samples of whether the toe is in contact,
counts liftoffs, and applies a liftoff-triggered change only while the toe is unloaded (docs/physics.md
section 4), a time-triggered change at the first sample at or after its time.

**Reading.** "Only while the toe is unloaded" must also hold *after* the change: a surface that
comes back up (the end of the drop) waits until the toe has risen above the new height, or it
would push into the toe just after liftoff and load it. The model therefore also takes the toe
height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["GroundSurface", "GroundChange", "GroundSchedule", "GroundModel"]


def _finite(owner: str, name: str, value: object, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{owner}.{name} must be >= {minimum}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class GroundSurface:
    """The ground under the toe.

    Parameters
    ----------
    height : float
        Surface height y_g [m].
    compliance : float
        Compliance c_g [m/N], >= 0; 0 is rigid, 1e-4 is a 10 kN/m spring.
    """

    height: float = 0.0
    compliance: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "height", _finite("GroundSurface", "height", self.height))
        object.__setattr__(self, "compliance", _finite("GroundSurface", "compliance", self.compliance, 0.0))


@dataclass(frozen=True)
class GroundChange:
    """One change of the surface, triggered by the n-th liftoff or by a time.

    Parameters
    ----------
    surface : GroundSurface
        The surface from the change on.
    after_liftoff : int or None
        Apply after this many liftoffs (1 = after the first), once the toe is unloaded.
    at_time : float or None
        Apply at this time [s]. Exactly one of ``after_liftoff`` and ``at_time`` is given.
    """

    surface: GroundSurface
    after_liftoff: int | None = None
    at_time: float | None = None

    def __post_init__(self) -> None:
        if (self.after_liftoff is None) == (self.at_time is None):
            raise ValueError(
                f"GroundChange needs exactly one trigger, got after_liftoff={self.after_liftoff!r}, at_time={self.at_time!r}"
            )
        if self.after_liftoff is not None and (
            isinstance(self.after_liftoff, bool) or not isinstance(self.after_liftoff, int) or self.after_liftoff < 1
        ):
            raise ValueError(f"GroundChange.after_liftoff must be an integer >= 1, got {self.after_liftoff!r}")
        if self.at_time is not None:
            object.__setattr__(self, "at_time", _finite("GroundChange", "at_time", self.at_time))


@dataclass(frozen=True)
class GroundSchedule:
    """An initial surface and the changes that follow it.

    Parameters
    ----------
    initial : GroundSurface
        The surface at t = 0.
    changes : tuple of GroundChange
        Applied in trigger order; liftoff changes by liftoff number, time changes by time.
    name : str
        A label for reports.
    """

    initial: GroundSurface = GroundSurface()
    changes: tuple[GroundChange, ...] = ()
    name: str = "custom"

    def __post_init__(self) -> None:
        object.__setattr__(self, "changes", tuple(self.changes))
        for change in self.changes:
            if not isinstance(change, GroundChange):
                raise ValueError(f"GroundSchedule.changes holds {change!r}, not a GroundChange")

    @property
    def change_times(self) -> tuple[float, ...]:
        """The times of the time-triggered changes [s], sorted."""
        return tuple(sorted(c.at_time for c in self.changes if c.at_time is not None))


class GroundModel:
    """Plays a :class:`GroundSchedule` from samples of the toe's contact state.

    Parameters
    ----------
    schedule : GroundSchedule
        What to play.
    """

    def __init__(self, schedule: GroundSchedule) -> None:
        self.schedule = schedule
        self._by_liftoff = sorted((c for c in schedule.changes if c.after_liftoff is not None), key=lambda c: c.after_liftoff)
        self._by_time = sorted((c for c in schedule.changes if c.at_time is not None), key=lambda c: c.at_time)
        self.reset()

    def reset(self) -> None:
        """Back to the initial surface with no liftoff counted."""
        self.surface = self.schedule.initial
        self.liftoff_count = 0
        self._was_in_contact = False
        self._next_liftoff_change = 0
        self._next_time_change = 0

    def snapshot(self) -> tuple:
        """Everything needed to restore the model exactly."""
        return (self.surface, self.liftoff_count, self._was_in_contact, self._next_liftoff_change, self._next_time_change)

    def restore(self, snapshot: tuple) -> None:
        """Undo to a :meth:`snapshot`."""
        (self.surface, self.liftoff_count, self._was_in_contact, self._next_liftoff_change, self._next_time_change) = snapshot

    def pending_height(self) -> float | None:
        """Height [m] of the next liftoff-triggered change if it is due but waits for the toe
        to clear it, else None."""
        if self._next_liftoff_change < len(self._by_liftoff):
            change = self._by_liftoff[self._next_liftoff_change]
            if change.after_liftoff <= self.liftoff_count:
                return change.surface.height
        return None

    def update(self, time: float, in_contact: bool, toe_height: float = math.inf) -> GroundSurface:
        """Take one sample of the toe's state and return the surface from now on.

        Parameters
        ----------
        time : float
            Sample time [s].
        in_contact : bool
            Whether the toe is loaded at ``time``. A fall from ``True`` to ``False`` counts
            as a liftoff, so samples must be closer together than a flight phase is long.
        toe_height : float
            Toe height [m] at ``time``; a liftoff-triggered change waits until the toe is above
            the new surface. The default (infinity) applies it as soon as the toe is unloaded.

        Returns
        -------
        GroundSurface
            The surface to hold until the next sample.
        """
        in_contact = bool(in_contact)
        if self._was_in_contact and not in_contact:
            self.liftoff_count += 1
        self._was_in_contact = in_contact
        while self._next_time_change < len(self._by_time) and self._by_time[self._next_time_change].at_time <= time:
            self.surface = self._by_time[self._next_time_change].surface
            self._next_time_change += 1
        if not in_contact:
            while (pending := self.pending_height()) is not None and toe_height > pending:
                self.surface = self._by_liftoff[self._next_liftoff_change].surface
                self._next_liftoff_change += 1
        return self.surface
