"""The ground of docs/physics.md section 4 as the reference plays it, written out again here.

The reference must not run the ground package's player (:class:`ground.GroundModel`), which it
checks: it reads the :class:`ground.GroundSchedule` as data (an initial surface and a list of
changes) and plays it at the events the solver locates:

- a time-triggered change applies at its time (a segment ends there);
- a liftoff-triggered change is due from the n-th liftoff on and applies while the toe is
  unloaded and above the new surface ("only while the toe is unloaded" also after the change:
  a surface that comes back up waits for the toe to clear it; the reference locates that
  crossing as an event of its own).
"""

from __future__ import annotations

from ground import GroundSchedule

__all__ = ["Terrain"]


class Terrain:
    """The surface under the toe, switched as the run goes.

    Parameters
    ----------
    schedule : GroundSchedule
        Read as data only.

    Attributes
    ----------
    height, compliance : float
        The current surface [m], [m/N].
    liftoffs : int
        Liftoffs counted so far.
    """

    def __init__(self, schedule: GroundSchedule) -> None:
        self.height, self.compliance = schedule.initial.height, schedule.initial.compliance
        self.liftoffs = 0
        # (trigger, height, compliance) in the order they are played; equal triggers keep the
        # schedule's order.
        self._after_liftoff = sorted(
            ((c.after_liftoff, c.surface.height, c.surface.compliance) for c in schedule.changes if c.after_liftoff is not None),
            key=lambda change: change[0],
        )
        self._at_time = sorted(
            ((c.at_time, c.surface.height, c.surface.compliance) for c in schedule.changes if c.at_time is not None),
            key=lambda change: change[0],
        )

    def waiting_height(self) -> float | None:
        """Height [m] of the liftoff change that is due but not applied yet, else None."""
        if self._after_liftoff and self._after_liftoff[0][0] <= self.liftoffs:
            return self._after_liftoff[0][1]
        return None

    def play(self, t: float, loaded: bool, toe_height: float) -> None:
        """Apply whatever is due at ``t`` [s], with the toe ``loaded`` or at ``toe_height`` [m]."""
        while self._at_time and self._at_time[0][0] <= t:
            _, self.height, self.compliance = self._at_time.pop(0)
        if loaded:
            return
        while (waiting := self.waiting_height()) is not None and toe_height > waiting:
            _, self.height, self.compliance = self._after_liftoff.pop(0)
