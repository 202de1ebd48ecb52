"""Where a reference segment ends, and what it locates on the way: the event functions."""

from __future__ import annotations

from cosim.analysis.reference.model import LOOK_AHEAD, HopperOde, Mode

__all__ = ["make_events"]


def make_events(ode: HopperOde, mode: Mode, t_start: float, waiting: float | None) -> tuple[list, list[str]]:
    """The event functions of one segment and their kinds.

    Terminal ones end the segment (touchdown, liftoff, saturation edges, the toe clearing a
    raised ground that waits, ``waiting`` [m]); the others are only located (apex, peak force,
    spring bottoming).
    """
    events, kinds = [], []

    def add(function, direction: float, terminal: bool, kind: str) -> None:
        if terminal:
            # A terminal event's function starts on the side opposite to its direction (that
            # is what the mode means). Right at the segment start, where the state sits on the
            # surface the previous segment ended on, the function is pinned to that side:
            # otherwise round-off of the dense output can flip its sign there and scipy's
            # root bracketing fails ("f(a) and f(b) must have different signs").
            raw = function

            def function(t, s, raw=raw, side=-direction):
                value = raw(t, s)
                if t - t_start <= LOOK_AHEAD and value * side <= 0.0:
                    return side * 1e-300
                return value

        function.direction = direction
        function.terminal = terminal
        events.append(function)
        kinds.append(kind)

    if mode.contact:
        add(lambda t, s: ode.overlap(mode, s), -1.0, True, "liftoff")
        add(lambda t, s: -s[1] + ode.rho * s[3], -1.0, False, "peak_force")
        bottom = ode.k * ode.plant.spring_rest_length / ode.stiffness(mode)
        add(lambda t, s: ode.overlap(mode, s) - bottom, 1.0, False, "spring_bottomed")
    else:
        add(lambda t, s: ode.overlap(mode, s), 1.0, True, "touchdown")
        add(lambda t, s: s[1], -1.0, False, "apex")
        if waiting is not None:
            add(lambda t, s: ode.toe_height(s) - waiting, 1.0, True, "toe_clears_ground_change")
    if ode.law is not None:
        if mode.saturation == 0:
            add(lambda t, s: ode.raw_torque(mode, t, s) - ode.limit, 1.0, True, "saturation_on_upper")
            add(lambda t, s: ode.raw_torque(mode, t, s) + ode.limit, -1.0, True, "saturation_on_lower")
        elif mode.saturation > 0:
            add(lambda t, s: ode.raw_torque(mode, t, s) - ode.limit, -1.0, True, "saturation_off")
        else:
            add(lambda t, s: ode.raw_torque(mode, t, s) + ode.limit, 1.0, True, "saturation_off")
    return events, kinds
