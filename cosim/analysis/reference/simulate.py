"""Monolithic reference: plant, ground and continuous controller in one stiff ODE.

This is an *independent* check of everything else, as the thesis simulated with ode15s: the
equations of MODEL.md are written out here again (not taken from the exact stepper), solved by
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

from controller import FLIGHT_MODE, FORCE_MODE, ForceController, ForceControllerParameters
from ground import GroundModel, GroundSchedule
from plant import PlantParameters

from cosim.result import ResultEvent, SimulationResult

# [s] How far past an instant a mode decision looks (see ``mode_after``): far above the
# solver's event-location error (about 1e-15 s), far below any time scale of the model.
_LOOK_AHEAD = 1e-10

__all__ = ["ReferenceOptions", "simulate_reference", "PLANT_COLUMNS", "CONTROLLER_COLUMNS", "GROUND_COLUMNS"]

PLANT_COLUMNS = (
    "body_height", "body_velocity", "motor_angle", "motor_velocity", "spring_deflection",
    "spring_deflection_rate", "spring_force", "toe_height", "in_contact", "applied_motor_torque",
    "motor_power", "spring_power", "spring_bottomed", "ground_deflection", "mechanical_energy", "motor_work",
    "actuator_length", "actuator_out_of_travel", "body_below_ground",
)
GROUND_COLUMNS = ("ground_height", "ground_compliance")
CONTROLLER_COLUMNS = ("motor_torque", "desired_force", "mode")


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
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    sample_interval: float = 5e-4
    max_segments: int = 100_000


class _Mode:
    """What stays fixed over one integration segment."""

    __slots__ = ("contact", "control", "saturation", "height", "compliance", "window_start")

    def __init__(
        self, contact: bool, control: int, saturation: int, height: float, compliance: float,
        window_start: float | None = None,
    ) -> None:
        self.contact, self.control, self.saturation = contact, control, saturation
        self.height, self.compliance = height, compliance
        # Nominal touchdown time of the stance window the segment lies in, None outside one.
        self.window_start = window_start


def simulate_reference(
    plant: PlantParameters,
    schedule: GroundSchedule,
    controller: ForceControllerParameters | None,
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
    controller : ForceControllerParameters or None
        The force controller, or None for the passive (locked-motor) hopper.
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
    if not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time) and stop_time > 0):
        raise ValueError(f"simulate_reference: stop_time must be a finite number > 0, got {stop_time!r}")
    if controller is not None and plant.motor_locked:
        raise ValueError("simulate_reference: a locked motor takes no controller (pass controller=None)")
    if controller is None and not plant.motor_locked:
        raise ValueError("simulate_reference: without a controller the motor must be locked (motor_locked=True)")

    m, g, k = plant.body_mass, plant.gravity, plant.spring_stiffness
    rho, inertia = plant.transmission, plant.rotor_inertia
    rest = plant.actuator_rest_length + plant.spring_rest_length
    locked = plant.motor_locked
    limit = plant.motor_torque_limit
    law = ForceController(controller) if controller is not None else None

    def toe_height(s: np.ndarray) -> float:
        """Height of the unloaded toe [m] (only meaningful in flight)."""
        return s[0] - rest - rho * s[2]

    def overlap(mode: _Mode, s: np.ndarray) -> float:
        return mode.height + rest - s[0] + rho * s[2]

    def stiffness(mode: _Mode) -> float:
        return 1.0 / (1.0 / k + mode.compliance)

    def measurements(mode: _Mode, s: np.ndarray) -> tuple[float, float]:
        """Spring deflection x [m] and rate x' [m/s]."""
        if not mode.contact:
            return 0.0, 0.0
        ratio = stiffness(mode) / k
        return ratio * overlap(mode, s), ratio * (-s[1] + rho * s[3])

    def raw_torque(mode: _Mode, t: float, s: np.ndarray) -> float:
        x, xdot = measurements(mode, s)
        desired, desired_rate = desired_force(mode, t)
        return law.torque_law(mode.control, desired, desired_rate, x, xdot, s[2], s[3])

    def applied_torque(mode: _Mode, t: float, s: np.ndarray) -> float:
        if law is None:
            return 0.0
        if mode.saturation:
            return mode.saturation * limit
        return raw_torque(mode, t, s)

    def rhs(t: float, s: np.ndarray, mode: _Mode) -> list[float]:
        force = stiffness(mode) * overlap(mode, s) if mode.contact else 0.0
        if locked:
            return [s[1], force / m - g, 0.0, 0.0, 0.0]
        tau = applied_torque(mode, t, s)
        return [s[1], force / m - g, s[3], (tau - rho * force) / inertia, tau * s[3]]

    def jacobian(t: float, s: np.ndarray, mode: _Mode) -> np.ndarray:
        """Analytic d(rhs)/d(state): cheaper and better conditioned than finite differences."""
        k_e = stiffness(mode) if mode.contact else 0.0
        jac = np.zeros((5, 5))
        jac[0, 1] = 1.0
        jac[1, 0], jac[1, 2] = -k_e / m, rho * k_e / m
        if locked:
            return jac
        # d tau / d (y, v, theta, omega) of the law in this segment's branch.
        grad = np.zeros(4)
        if law is not None and not mode.saturation:
            p = law.parameters
            if mode.control == FORCE_MODE:
                per_force = 1.0 / (rho * p.spring_stiffness)
                grad[0] = (-rho + p.force_kp * per_force) * k_e
                grad[2] = -rho * grad[0]
                grad[1] = p.force_kd * per_force * k_e
                grad[3] = -rho * grad[1]
            else:
                grad[2], grad[3] = -p.retract_kp, -p.retract_kd
        tau = applied_torque(mode, t, s)
        jac[2, 3] = 1.0
        jac[3, :4] = grad / inertia
        jac[3, 0] += rho * k_e / inertia
        jac[3, 2] -= rho * rho * k_e / inertia
        jac[4, :4] = s[3] * grad
        jac[4, 3] += tau
        return jac

    def make_events(mode: _Mode, t_start: float) -> tuple[list, list[str]]:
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
                    if t - t_start <= _LOOK_AHEAD and value * side <= 0.0:
                        return side * 1e-300
                    return value

            function.direction = direction
            function.terminal = terminal
            events.append(function)
            kinds.append(kind)

        if mode.contact:
            add(lambda t, s: overlap(mode, s), -1.0, True, "liftoff")
            add(lambda t, s: -s[1] + rho * s[3], -1.0, False, "peak_force")
            bottom = k * plant.spring_rest_length / stiffness(mode)
            add(lambda t, s: overlap(mode, s) - bottom, 1.0, False, "spring_bottomed")
        else:
            add(lambda t, s: overlap(mode, s), 1.0, True, "touchdown")
            add(lambda t, s: s[1], -1.0, False, "apex")
            waiting = ground.pending_height()
            if waiting is not None:
                add(lambda t, s: toe_height(s) - waiting, 1.0, True, "toe_clears_ground_change")
        if law is not None:
            if mode.saturation == 0:
                add(lambda t, s: raw_torque(mode, t, s) - limit, 1.0, True, "saturation_on_upper")
                add(lambda t, s: raw_torque(mode, t, s) + limit, -1.0, True, "saturation_on_lower")
            elif mode.saturation > 0:
                add(lambda t, s: raw_torque(mode, t, s) - limit, -1.0, True, "saturation_off")
            else:
                add(lambda t, s: raw_torque(mode, t, s) + limit, 1.0, True, "saturation_off")
        return events, kinds

    def window_of(t_mid: float) -> float | None:
        if law is None:
            return None
        nominal = law.nominal
        start = nominal.touchdown_time(int(t_mid // nominal.period) + 1)
        return start if start < t_mid < start + nominal.stance_duration else None

    def control_mode(contact: bool, window_start: float | None) -> int:
        if law is None:
            return FLIGHT_MODE
        return FORCE_MODE if contact or window_start is not None else FLIGHT_MODE

    def desired_force(mode: _Mode, t: float) -> tuple[float, float]:
        if mode.window_start is None:
            return 0.0, 0.0
        s = t - mode.window_start
        return law.nominal.stance_force(s), law.nominal.stance_force_rate(s)

    # Mode decisions are taken a hair after the instant (state extrapolated by _LOOK_AHEAD along
    # the right-hand side), so that a state sitting exactly on a switching surface, as it does
    # after every located event, is put on the side it is about to enter.
    def ahead(mode: _Mode, t: float, s: np.ndarray) -> np.ndarray:
        return s + _LOOK_AHEAD * np.asarray(rhs(t, s, mode))

    def contact_after(t: float, s: np.ndarray, height: float, compliance: float) -> bool:
        probe = _Mode(False, FLIGHT_MODE, 0, height, compliance)
        return overlap(probe, s) + _LOOK_AHEAD * (-s[1] + rho * s[3]) > 0.0

    def saturation_after(mode: _Mode, t: float, s: np.ndarray) -> int:
        if law is None:
            return 0
        tau = raw_torque(mode, t + _LOOK_AHEAD, ahead(mode, t, s))
        return 1 if tau > limit else (-1 if tau < -limit else 0)

    def mode_after(t: float, s: np.ndarray) -> _Mode:
        window = window_of(t + _LOOK_AHEAD)
        mode = _Mode(contact, control_mode(contact, window), 0, surface.height, surface.compliance, window)
        mode.saturation = saturation_after(mode, t, s)
        return mode

    # Fixed boundaries: nominal window edges (controller) and timed ground changes.
    boundaries = set(schedule.change_times)
    if law is not None:
        nominal = law.nominal
        hop = 1
        while nominal.touchdown_time(hop) < stop_time:
            boundaries.update((nominal.touchdown_time(hop), nominal.liftoff_time(hop)))
            hop += 1
    boundaries = sorted(b for b in boundaries if 0.0 < b < stop_time) + [float(stop_time)]

    ground = GroundModel(schedule)
    state = np.array([plant.initial_body_height, 0.0, plant.initial_motor_angle, 0.0, 0.0])
    t = 0.0
    surface = ground.surface
    contact = contact_after(0.0, state, surface.height, surface.compliance)
    surface = ground.update(0.0, contact, toe_height(state))
    events: list[ResultEvent] = []

    sample_count = int(math.floor(stop_time / options.sample_interval + 1e-9)) + 1
    grid = np.arange(sample_count) * options.sample_interval

    def settle(t: float, s: np.ndarray) -> None:
        """Switch contact if the state is about to cross the surface, then play the ground."""
        nonlocal contact, surface
        now = contact_after(t, s, surface.height, surface.compliance)
        if now != contact:
            contact = now
            events.append(ResultEvent("touchdown" if contact else "liftoff", t, "reference"))
        surface = ground.update(t, contact, toe_height(s) + _LOOK_AHEAD * (s[1] - rho * s[3]))

    times: list[np.ndarray] = [np.array([0.0])]
    states: list[np.ndarray] = [state[None, :].copy()]
    modes: list[list[_Mode]] = [[mode_after(0.0, state)]]
    next_boundary = 0
    next_grid = 1
    for _ in range(options.max_segments):
        while next_boundary < len(boundaries) and boundaries[next_boundary] <= t:
            next_boundary += 1
        if t >= stop_time:
            break
        segment_end = boundaries[next_boundary]
        mode = mode_after(t, state)
        functions, kinds = make_events(mode, t)
        solution = _integrate(
            lambda time_, s_: rhs(time_, s_, mode), lambda time_, s_: jacobian(time_, s_, mode),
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
        settle(t, state)
        times.append(np.array([t]))
        states.append(state[None, :].copy())
        modes.append([mode_after(t, state)])
        if next_grid < sample_count and grid[next_grid] == t:
            next_grid += 1
    else:
        raise RuntimeError(f"reference: more than {options.max_segments} segments before t = {stop_time!r} s")

    time = np.concatenate(times)
    values = np.vstack(states)
    flat_modes = [mode for chunk in modes for mode in chunk]
    order = np.argsort(time, kind="stable")
    time, values = time[order], values[order]
    flat_modes = [flat_modes[i] for i in order]
    # Drop repeated instants, keeping the last (the value just after an event).
    keep = np.ones(len(time), dtype=bool)
    keep[:-1] = time[1:] != time[:-1]
    time, values = time[keep], values[keep]
    flat_modes = [mode for mode, kept in zip(flat_modes, keep) if kept]
    events.sort(key=lambda e: e.time)
    columns = _columns(plant, law, time, values, flat_modes, desired_force)
    return SimulationResult(time, columns, events, True, {"solver": "Radau", "rtol": options.rtol, "atol": options.atol})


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
            if "different signs" not in str(error) or end - t_start <= 2 * _LOOK_AHEAD:
                raise
            end -= _LOOK_AHEAD * max(1.0, abs(end)) * 1e-2
    raise RuntimeError(f"reference: event location failed near t = {t_end!r} s")


def _columns(
    plant: PlantParameters, law: ForceController | None, time: np.ndarray, values: np.ndarray,
    modes: list[_Mode], desired_force,
) -> dict:
    k, rho = plant.spring_stiffness, plant.transmission
    rest = plant.actuator_rest_length + plant.spring_rest_length
    y, v, theta, omega, work = values.T
    height = np.array([mode.height for mode in modes])
    compliance = np.array([mode.compliance for mode in modes])
    contact = np.array([mode.contact for mode in modes])
    stiffness = 1.0 / (1.0 / k + compliance)
    overlap = height + rest - y + rho * theta
    force = np.where(contact, stiffness * np.maximum(overlap, 0.0), 0.0)
    rate = np.where(contact, stiffness / k * (-v + rho * omega), 0.0)
    deflection = force / k
    columns = {}
    if law is None:
        torque = rho * force
        power = np.zeros_like(force)
    else:
        torque = np.empty_like(force)
        desired = np.empty_like(force)
        control = np.empty_like(force)
        for i, (t, mode) in enumerate(zip(time, modes)):
            target, target_rate = desired_force(mode, t)
            raw = law.torque_law(mode.control, target, target_rate, deflection[i], rate[i], theta[i], omega[i])
            torque[i] = law.saturate(raw)
            desired[i] = max(target, 0.0)
            control[i] = mode.control
        power = torque * omega
    energy = 0.5 * plant.body_mass * v**2 + plant.body_mass * plant.gravity * y + 0.5 * plant.rotor_inertia * omega**2
    energy += 0.5 * force * deflection + 0.5 * force**2 * compliance
    plant_values = {
        "body_height": y, "body_velocity": v, "motor_angle": theta, "motor_velocity": omega,
        "spring_deflection": deflection, "spring_deflection_rate": rate, "spring_force": force,
        "toe_height": np.where(contact, height - force * compliance, height - overlap),
        "in_contact": contact.astype(float), "applied_motor_torque": torque, "motor_power": power,
        "spring_power": force * rate, "spring_bottomed": (deflection >= plant.spring_rest_length).astype(float),
        "ground_deflection": force * compliance, "mechanical_energy": energy, "motor_work": work,
        "actuator_length": plant.actuator_rest_length + rho * theta,
        "actuator_out_of_travel": ((plant.actuator_rest_length + rho * theta < 0.0)
                                   | (plant.actuator_rest_length + rho * theta > plant.actuator_max_length)).astype(float),
        "body_below_ground": (y < height).astype(float),
    }
    for name in PLANT_COLUMNS:
        columns[f"plant.{name}"] = plant_values[name]
    columns["ground.ground_height"] = height
    columns["ground.ground_compliance"] = compliance
    if law is not None:
        columns["controller.motor_torque"] = torque
        columns["controller.desired_force"] = desired
        columns["controller.mode"] = control
    return columns
