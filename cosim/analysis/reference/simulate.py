"""Monolithic reference: plant, ground and continuous controller in one stiff ODE.

This is an *independent* check of everything else, as the thesis simulated with ode15s: the
equations of docs/physics.md are written out here again (the plant's in :mod:`.model`, not taken from
the exact stepper; the controller's in :mod:`.law`, the ground's in :mod:`.terrain`, not taken
from the packages they check, of which only parameter records are read), solved by
``scipy.integrate.solve_ivp`` with the Radau method at tight tolerances, and every place where
the right-hand side changes form ends an integration segment at a located event:

- touchdown and liftoff (overlap d = 0), where the ground schedule is also played;
- the edges of the nominal stance window, where the controller's desired-force rate jumps;
- entering and leaving torque saturation;
- time-triggered ground changes.

Apex, peak force (d' = 0 in contact) and spring bottoming are located too, without ending the
segment. The controller is continuous (evaluated at every solver stage), so the result is what
an infinitely fast controller would give: the limit a co-simulation converges to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from controller import ForceControllerParameters, PredictiveControllerParameters
from cosim.analysis.reference.columns import result_columns
from cosim.analysis.reference.events import make_events
from cosim.analysis.reference.model import LOOK_AHEAD, HopperOde, Mode
from cosim.analysis.reference.sampled import SampledController, sample_times
from cosim.analysis.reference.terrain import Terrain
from cosim.result import ResultEvent, SimulationResult
from ground import GroundSchedule
from plant import PlantParameters

__all__ = ["ReferenceOptions", "simulate_reference"]


@dataclass(frozen=True)
class ReferenceOptions:
    """Solver settings of the reference.

    Attributes
    ----------
    rtol, atol : float
        Radau tolerances (atol in the state's units: m, m/s, rad, rad/s, J).
    sample_interval : float
        Output grid [s]; event instants are added to it.
    max_segments : int
        Guard against an event cascade (each segment costs a solver start).
    controller_period : float
        Sample-and-hold period of a sampled controller (the predictive law) [s]: the
        co-simulation's communication step it is compared with.
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    sample_interval: float = 5e-4
    max_segments: int = 100_000
    controller_period: float = 1e-3


class _Contact:
    """Contact and ground surface as the run goes: switched at located events, the ground's
    schedule played at each switch."""

    def __init__(self, ode: HopperOde, schedule: GroundSchedule, state: np.ndarray, events: list[ResultEvent],
                 sampler: SampledController | None = None) -> None:
        self.ode, self.events, self.sampler = ode, events, sampler
        self.ground = Terrain(schedule)
        self.contact = ode.contact_after(0.0, state, self.ground.height, self.ground.compliance)
        self.ground.play(0.0, self.contact, ode.toe_height(state))

    def settle(self, t: float, s: np.ndarray) -> None:
        """Switch contact if the state is about to cross the surface, then play the ground."""
        ode, ground = self.ode, self.ground
        now = ode.contact_after(t, s, ground.height, ground.compliance)
        if now != self.contact:
            self.contact = now
            ground.liftoffs += not now
            self.events.append(ResultEvent("touchdown" if self.contact else "liftoff", t, "reference"))
        ground.play(t, self.contact, ode.toe_height(s) + LOOK_AHEAD * (s[1] - ode.rho * s[3]))

    def mode_after(self, t: float, s: np.ndarray) -> Mode:
        """The segment mode that starts at ``t`` in state ``s``."""
        ode = self.ode
        window = ode.window_of(t + LOOK_AHEAD)
        mode = Mode(self.contact, ode.control_mode(self.contact, window), 0, self.ground.height,
                    self.ground.compliance, window)
        mode.saturation = ode.saturation_after(mode, t, s)
        if self.sampler is not None:
            self.sampler.sample_if_due(t, ode, self.contact, self.ground.height, self.ground.compliance, s)
            self.sampler.hold(mode)
        return mode


def _boundaries(ode: HopperOde, schedule: GroundSchedule, stop_time: float, period: float | None = None) -> list[float]:
    """Fixed segment ends: nominal window edges (continuous controller), the sample instants
    (sampled controller, every ``period``), timed ground changes, the stop time."""
    boundaries = set(schedule.change_times)
    if period is not None:
        boundaries.update(sample_times(period, stop_time))
    if ode.law is not None:
        nominal = ode.law.nominal
        hop = 1
        while nominal.touchdown(hop) < stop_time:
            boundaries.update((nominal.touchdown(hop), nominal.touchdown(hop) + nominal.stance))
            hop += 1
    return sorted(b for b in boundaries if 0.0 < b < stop_time) + [float(stop_time)]


def _check_arguments(plant: PlantParameters, controller, stop_time) -> None:
    if not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time) and stop_time > 0):
        raise ValueError(f"simulate_reference: stop_time must be a finite number > 0, got {stop_time!r}")
    if controller is not None and plant.motor_locked:
        raise ValueError("simulate_reference: a locked motor takes no controller (pass controller=None)")
    if controller is None and not plant.motor_locked:
        raise ValueError("simulate_reference: without a controller the motor must be locked (motor_locked=True)")


def simulate_reference(
    plant: PlantParameters,
    schedule: GroundSchedule,
    controller: ForceControllerParameters | PredictiveControllerParameters | None,
    stop_time: float,
    options: ReferenceOptions = ReferenceOptions(),
) -> SimulationResult:
    """Simulate the hopper as one ODE from t = 0 to ``stop_time``.

    Parameters
    ----------
    plant : PlantParameters
        Mechanics. With ``motor_locked`` the motor does not move and ``controller`` must be None.
    schedule : GroundSchedule
        The ground.
    controller : ForceControllerParameters, PredictiveControllerParameters or None
        The thesis's continuous force controller, the predictive law (sampled and held every
        ``options.controller_period``), or None for the passive (locked-motor) hopper.
    stop_time : float
        End of the run [s], > 0.
    options : ReferenceOptions
        Solver settings.

    Returns
    -------
    SimulationResult
        Columns ``plant.*``, ``ground.*`` and (with a controller) ``controller.*``, sampled on
        ``k * sample_interval`` plus every event instant (values just after the event).
    """
    _check_arguments(plant, controller, stop_time)
    ode = HopperOde(plant, controller)
    sampler = SampledController(controller, options.controller_period) if ode.sampled else None
    boundaries = _boundaries(ode, schedule, stop_time, options.controller_period if sampler else None)
    state = np.array([plant.initial_body_height, 0.0, plant.initial_motor_angle, 0.0, 0.0])
    t = 0.0
    events: list[ResultEvent] = []
    run = _Contact(ode, schedule, state, events, sampler)

    sample_count = int(math.floor(stop_time / options.sample_interval + 1e-9)) + 1
    grid = np.arange(sample_count) * options.sample_interval
    times: list[np.ndarray] = [np.array([0.0])]
    states: list[np.ndarray] = [state[None, :].copy()]
    modes: list[list[Mode]] = [[run.mode_after(0.0, state)]]
    next_boundary = 0
    next_grid = 1
    for _ in range(options.max_segments):
        while next_boundary < len(boundaries) and boundaries[next_boundary] <= t:
            next_boundary += 1
        if t >= stop_time:
            break
        segment_end = boundaries[next_boundary]
        mode = run.mode_after(t, state)
        functions, kinds = make_events(ode, mode, t, run.ground.waiting_height())
        solution = _integrate(
            lambda time_, s_, mode=mode: ode.rhs(time_, s_, mode), lambda time_, s_, mode=mode: ode.jacobian(time_, s_, mode),
            t, segment_end, state, functions, options,
        )
        if solution.status < 0:
            raise RuntimeError(f"reference solver failed at t = {solution.t[-1]!r} s: {solution.message}")
        t_start, t = t, float(solution.t[-1])
        state = solution.y[:, -1].copy()
        # Samples of this segment: grid points inside it and the non-terminal events.
        stop_grid = next_grid
        while stop_grid < sample_count and grid[stop_grid] < t:
            stop_grid += 1
        sample_t = list(grid[next_grid:stop_grid])
        next_grid = stop_grid
        for function, kind, hits in zip(functions, kinds, solution.t_events):
            for hit in hits:
                if not function.terminal and hit > t_start:
                    events.append(ResultEvent(kind, float(hit), "reference"))
                    sample_t.append(float(hit))
        if sample_t:
            sample_t.sort()
            times.append(np.array(sample_t))
            states.append(solution.sol(np.array(sample_t)).T)
            modes.append([mode] * len(sample_t))
        # The sample at the end of the segment carries the values just after it.
        run.settle(t, state)
        times.append(np.array([t]))
        states.append(state[None, :].copy())
        modes.append([run.mode_after(t, state)])
        if next_grid < sample_count and grid[next_grid] == t:
            next_grid += 1
    else:
        raise RuntimeError(f"reference: more than {options.max_segments} segments before t = {stop_time!r} s")

    events.sort(key=lambda e: e.time)
    time, values, flat_modes = _in_time_order(times, states, modes)
    columns = result_columns(plant, ode, time, values, flat_modes)
    return SimulationResult(time, columns, events, True, {"solver": "Radau", "rtol": options.rtol, "atol": options.atol})


def _in_time_order(times: list[np.ndarray], states: list[np.ndarray], modes: list[list[Mode]]):
    """Samples sorted by time; of repeated instants the last is kept (the value just after an event)."""
    time = np.concatenate(times)
    values = np.vstack(states)
    flat_modes = [mode for chunk in modes for mode in chunk]
    order = np.argsort(time, kind="stable")
    time, values = time[order], values[order]
    flat_modes = [flat_modes[i] for i in order]
    keep = np.ones(len(time), dtype=bool)
    keep[:-1] = time[1:] != time[:-1]
    time, values = time[keep], values[keep]
    flat_modes = [mode for mode, kept in zip(flat_modes, keep) if kept]
    return time, values, flat_modes


def _integrate(rhs, jac, t_start: float, t_end: float, state: np.ndarray, events: list, options: ReferenceOptions):
    """``solve_ivp`` over one segment, robust to an event that falls on the segment's end.

    When a surface is crossed exactly at ``t_end`` (a touchdown on a stance-window edge, as in
    the undisturbed run), the solver's end state and its dense output can disagree on the sign
    of the event function by round-off, and scipy's root bracketing fails. The segment is then
    ended a hair earlier; the next one starts on the surface and the look-ahead settles it.
    """
    end = t_end
    for _ in range(3):
        try:
            return solve_ivp(
                rhs, (t_start, end), state, method="Radau", jac=jac, events=events, dense_output=True,
                rtol=options.rtol, atol=options.atol,
            )
        except ValueError as error:
            if "different signs" not in str(error) or end - t_start <= 2 * LOOK_AHEAD:
                raise
            end -= LOOK_AHEAD * max(1.0, abs(end)) * 1e-2
    raise RuntimeError(f"reference: event location failed near t = {t_end!r} s")
