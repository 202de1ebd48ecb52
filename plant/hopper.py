"""The exact event-locating stepper of the hopper plant (docs/physics.md section 1).

:class:`HopperPlant` advances the state over a step with the inputs held (motor torque command,
ground height, ground compliance). Inside the step it goes from closed-form segment to
closed-form segment (:mod:`plant.segment`), switching mode at touchdown and liftoff and
recording apex and spring-bottoming events, all located analytically. The result is exact for
piecewise-constant inputs, and taking one step or many over the same interval gives the same
state up to round-off. The cost of a step is one segment plus one per event crossed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .parameters import PlantParameters, check_number
from .segment import Segment

__all__ = ["HopperPlant", "PlantState", "PlantEvent", "PlantOutputs", "EVENT_KINDS"]

EVENT_KINDS = ("touchdown", "liftoff", "apex", "spring_bottomed")

# Overlaps within this band of zero [m] count as "at the surface": a segment that starts there
# moving in the direction of the other mode switches at once. It absorbs the round-off of
# evaluating d = C - y + rho*theta (about 1e-17 m here); the time it can shift an event by is
# band / speed, below 1e-12 s for any touchdown faster than 0.1 mm/s.
_SURFACE_BAND = 1e-13
# A step that keeps switching mode without advancing is a modelling error (for instance a
# ground moved into a toe that keeps lifting off), not something to loop on for ever.
_MAX_ZERO_LENGTH_SEGMENTS = 8
# Events one step may hold. A motion the model describes has a handful; more means the state has
# left what it describes (a body kilometres up, landing on a bottomed spring that bounces at
# round-off lengths), and the step fails instead of collecting events until memory runs out.
_MAX_EVENTS_PER_STEP = 1000
_TRIG_CACHE_SIZE = 64


class PlantState(NamedTuple):
    """Complete state of the plant; with the parameters it determines every output.

    Immutable (a NamedTuple: cheap to build at every step, unlike a frozen dataclass).

    Attributes
    ----------
    time : float
        Simulation time [s].
    body_height, body_velocity : float
        y [m] and y' [m/s].
    motor_angle, motor_velocity : float
        theta [rad] and theta' [rad/s], motor side.
    in_contact : bool
        Whether the toe is on the ground (stance mode).
    motor_work : float
        Net work done by the motor since t = 0 [J], exact (tau_a * delta theta per segment).
    """

    time: float
    body_height: float
    body_velocity: float
    motor_angle: float
    motor_velocity: float
    in_contact: bool = False
    motor_work: float = 0.0


class PlantEvent(NamedTuple):
    """An event crossed inside a step.

    Attributes
    ----------
    kind : str
        One of ``touchdown``, ``liftoff``, ``apex``, ``spring_bottomed``.
    time : float
        When it happened [s].
    body_height, body_velocity : float
        The body's height [m] and velocity [m/s] at that instant.
    """

    kind: str
    time: float
    body_height: float
    body_velocity: float


class PlantOutputs(NamedTuple):
    """Outputs of the interface contract, at the end of a step (inputs held over that step).

    Attributes
    ----------
    body_height, body_velocity : float
        [m], [m/s].
    motor_angle, motor_velocity : float
        [rad], [rad/s].
    spring_deflection, spring_deflection_rate : float
        Spring compression x = F/k [m] and its rate [m/s].
    spring_force : float
        Toe force F = spring force = ground force [N], never negative.
    toe_height : float
        [m]: the free toe position in flight, y_g - F*c_g in contact.
    in_contact : bool
        Stance mode.
    applied_motor_torque : float
        Torque at the motor shaft after the limit [N.m]; with the motor locked, the torque the
        lock holds, (r/G)*F.
    motor_power : float
        tau_a * theta' [W] (0 when locked).
    spring_power : float
        Rate of energy stored in the spring, F * x' [W].
    spring_bottomed : bool
        The spring was at or beyond full compression (x >= l_s) at some time in the last step.
    ground_deflection : float
        F * c_g [m].
    mechanical_energy : float
        Kinetic + gravitational (y = 0 reference) + spring + ground-spring energy [J].
    motor_work : float
        Net motor work since t = 0 [J].
    actuator_length : float
        l_a + (r/G) theta [m].
    actuator_out_of_travel : bool
        The actuator is shorter than zero or longer than ``actuator_max_length``.
    body_below_ground : bool
        The body (centre of mass) is below the ground surface: a physically invalid state.
    stance_peak_force : float
        Largest toe force since the last touchdown (in stance) or of the last stance (in
        flight), located exactly inside the steps [N]: the true peak whatever the step.
    """

    body_height: float
    body_velocity: float
    motor_angle: float
    motor_velocity: float
    spring_deflection: float
    spring_deflection_rate: float
    spring_force: float
    toe_height: float
    in_contact: bool
    applied_motor_torque: float
    motor_power: float
    spring_power: float
    spring_bottomed: bool
    ground_deflection: float
    mechanical_energy: float
    motor_work: float
    actuator_length: float
    actuator_out_of_travel: bool
    body_below_ground: bool
    stance_peak_force: float


_make_outputs = tuple.__new__  # _make_outputs(PlantOutputs, values): values in field order, unchecked


class HopperPlant:
    """Hopper mechanics with an exact, event-locating step.

    Parameters
    ----------
    parameters : PlantParameters, optional
        Mechanical parameters; the defaults are docs/physics.md's.

    Examples
    --------
    >>> plant = HopperPlant(PlantParameters(motor_locked=True))
    >>> events = plant.step(0.2, motor_torque=0.0, ground_height=0.0, ground_compliance=0.0)
    >>> [e.kind for e in events]
    ['touchdown']
    """

    def __init__(self, parameters: PlantParameters | None = None) -> None:
        self.parameters = parameters if parameters is not None else PlantParameters()
        p = self.parameters
        self._rho = p.transmission
        self._rotor_inertia = p.rotor_inertia
        self._trig_cache: dict[tuple[float, float], tuple[float, float]] = {}
        self.state = self.initial_state()
        self._last_inputs = (0.0, 0.0, 0.0)
        self._bottomed_in_last_step = False
        self._stance_peak_force = 0.0

    # -- state -----------------------------------------------------------------------------
    def initial_state(self, time: float = 0.0) -> PlantState:
        """The state at rest at ``initial_body_height`` and ``initial_motor_angle``."""
        p = self.parameters
        return PlantState(time, p.initial_body_height, 0.0, p.initial_motor_angle, 0.0, False, 0.0)

    def reset(self, state: PlantState | None = None, ground_height: float = 0.0, ground_compliance: float = 0.0) -> None:
        """Set the state (default: the initial one) and the inputs the outputs refer to.

        The contact mode of ``state`` is re-derived from the geometry with the given ground,
        so a state built by hand cannot disagree with it.
        """
        state = state if state is not None else self.initial_state()
        overlap = self._overlap(state.body_height, state.motor_angle, ground_height)
        self.state = state._replace(in_contact=overlap > _SURFACE_BAND or (state.in_contact and overlap >= -_SURFACE_BAND))
        self._last_inputs = (0.0, float(ground_height), float(ground_compliance))
        self._bottomed_in_last_step = False
        self._stance_peak_force = self._effective_stiffness(ground_compliance) * max(overlap, 0.0) if self.state.in_contact else 0.0

    def snapshot(self) -> tuple:
        """Everything needed to restore the plant exactly (for FMI get/set FMU state)."""
        return (self.state, self._last_inputs, self._bottomed_in_last_step, self._stance_peak_force)

    def restore(self, snapshot: tuple) -> None:
        """Undo to a :meth:`snapshot`."""
        self.state, self._last_inputs, self._bottomed_in_last_step, self._stance_peak_force = snapshot

    # -- geometry --------------------------------------------------------------------------
    def _overlap(self, y: float, theta: float, ground_height: float) -> float:
        p = self.parameters
        return ground_height + p.actuator_rest_length + p.spring_rest_length - y + self._rho * theta

    def _effective_stiffness(self, ground_compliance: float) -> float:
        return 1.0 / (1.0 / self.parameters.spring_stiffness + ground_compliance)

    def applied_torque(self, motor_torque: float) -> float:
        """The torque the motor actually applies for a command: clipped to the limit [N.m]."""
        limit = self.parameters.motor_torque_limit
        return min(max(motor_torque, -limit), limit)

    # -- stepping --------------------------------------------------------------------------
    def _cached_trig(self, w: float, t: float) -> tuple[float, float]:
        key = (w, t)
        trig = self._trig_cache.get(key)
        if trig is None:
            if len(self._trig_cache) >= _TRIG_CACHE_SIZE:
                self._trig_cache.clear()
            trig = self._trig_cache[key] = (math.cos(w * t), math.sin(w * t))
        return trig

    def _segment(self, state: PlantState, tau_a: float, ground_height: float, stiffness: float) -> Segment:
        p = self.parameters
        locked = p.motor_locked
        rho, inertia = self._rho, self._rotor_inertia
        motor_accel = 0.0 if locked else tau_a / inertia
        overlap_accel = p.gravity + rho * motor_accel
        overlap_rate = -state.body_velocity + rho * state.motor_velocity
        if state.in_contact:
            body_gain = stiffness / p.body_mass
            motor_gain = 0.0 if locked else rho * stiffness / inertia
            w = math.sqrt(body_gain + rho * motor_gain)
        else:
            body_gain = motor_gain = w = 0.0
        return Segment(
            state.body_height, state.body_velocity, state.motor_angle, state.motor_velocity,
            self._overlap(state.body_height, state.motor_angle, ground_height), overlap_rate,
            p.gravity, motor_accel, body_gain, motor_gain, overlap_accel, w, locked,
        )

    @staticmethod
    def _switches_now(segment: Segment, in_contact: bool) -> bool:
        """Whether a segment starting at the surface leaves its mode at once."""
        d0, dv0 = segment.d0, segment.dv0
        if in_contact:
            return d0 < -_SURFACE_BAND or (d0 <= _SURFACE_BAND and (dv0 < 0.0 or (dv0 == 0.0 and segment.overlap_accel - segment.w**2 * d0 < 0.0)))
        return d0 > _SURFACE_BAND or (d0 >= -_SURFACE_BAND and (dv0 > 0.0 or (dv0 == 0.0 and segment.overlap_accel > 0.0)))

    # noqa: C901 below: one event-locating loop over the segments of a step; its branches are the cases of
    # one segment (flight, stance, locked, an event inside), read together, and it is the physics' hot path.
    def step(self, step_size: float, motor_torque: float, ground_height: float, ground_compliance: float) -> list[PlantEvent]:  # noqa: C901
        """Advance the state by ``step_size`` with the inputs held, exactly.

        Parameters
        ----------
        step_size : float
            Step length h [s], >= 0.
        motor_torque : float
            Motor torque command [N.m], clipped to +-motor_torque_limit (ignored when locked).
        ground_height : float
            Ground surface height y_g [m].
        ground_compliance : float
            Ground compliance c_g [m/N], >= 0 (0 is rigid).

        Returns
        -------
        list of PlantEvent
            The events crossed in ``(t, t + h]``, in time order.

        Raises
        ------
        ValueError
            For a negative or non-finite step or a non-finite or out-of-range input.
        """
        # Fast path for the usual finite floats; anything else goes through the full check,
        # which names the argument and the value.
        if not (type(step_size) is float and type(motor_torque) is float and type(ground_height) is float
                and type(ground_compliance) is float and step_size >= 0.0 and ground_compliance >= 0.0
                and math.isfinite(step_size + motor_torque + ground_height + ground_compliance)):
            step_size = check_number("HopperPlant.step", "step_size", step_size, "non_negative")
            motor_torque = check_number("HopperPlant.step", "motor_torque", motor_torque, "finite")
            ground_height = check_number("HopperPlant.step", "ground_height", ground_height, "finite")
            ground_compliance = check_number("HopperPlant.step", "ground_compliance", ground_compliance, "non_negative")
        h = step_size
        p = self.parameters
        tau_a = 0.0 if p.motor_locked else self.applied_torque(motor_torque)
        stiffness = self._effective_stiffness(ground_compliance)
        bottom_overlap = p.spring_stiffness * p.spring_rest_length / stiffness

        state = self.state
        start_time = state.time
        elapsed = 0.0
        events: list[PlantEvent] = []
        bottomed = False
        peak = self._stance_peak_force
        zero_length = 0
        while True:
            segment = self._segment(state, tau_a, ground_height, stiffness)
            if self._switches_now(segment, state.in_contact):
                zero_length += 1
                if zero_length > _MAX_ZERO_LENGTH_SEGMENTS:
                    raise RuntimeError(
                        f"HopperPlant.step: contact chatters at t = {start_time + elapsed!r} s "
                        f"(overlap {segment.d0!r} m, rate {segment.dv0!r} m/s)"
                    )
                state = state._replace(in_contact=not state.in_contact)
                if state.in_contact:
                    peak = 0.0
                events.append(PlantEvent("touchdown" if state.in_contact else "liftoff", start_time + elapsed, state.body_height, state.body_velocity))
                continue
            if state.in_contact and segment.d0 >= bottom_overlap - _SURFACE_BAND:
                bottomed = True
            remaining = h - elapsed
            if remaining <= 0.0:
                break
            # Candidate events of this mode; the earliest ends the segment.
            kind, t_event = None, remaining
            if state.in_contact:
                t = segment.overlap_crossing(0.0, False, t_event)
                if t is not None:
                    kind, t_event = "liftoff", t
                if segment.d0 < bottom_overlap - _SURFACE_BAND:
                    t = segment.overlap_crossing(bottom_overlap, True, t_event)
                    if t is not None and t < t_event:
                        kind, t_event = "spring_bottomed", t
            else:
                t = segment.overlap_crossing(0.0, True, t_event)
                if t is not None:
                    kind, t_event = "touchdown", t
                if state.body_velocity > 0.0:
                    t = state.body_velocity / p.gravity
                    if t < t_event or (kind is None and t <= t_event):
                        kind, t_event = "apex", t
            if state.in_contact:
                peak = max(peak, stiffness * segment.max_overlap(t_event))
            trig = self._cached_trig(segment.w, t_event) if segment.w > 0.0 and kind is None and elapsed == 0.0 else None
            y, v, theta, omega = segment.at(t_event, trig)
            work = state.motor_work + tau_a * (theta - state.motor_angle)
            if kind is None:
                state = PlantState(start_time + h, y, v, theta, omega, state.in_contact, work)
                break
            elapsed += t_event
            zero_length = 0
            in_contact = state.in_contact
            if kind == "apex":
                v = 0.0  # the root is exact; drop the round-off so the apex is not found twice
            elif kind == "spring_bottomed":
                bottomed = True
            else:
                in_contact = kind == "touchdown"
                if in_contact:
                    peak = 0.0
            event_time = start_time + elapsed
            state = PlantState(event_time, y, v, theta, omega, in_contact, work)
            events.append(PlantEvent(kind, event_time, y, v))
            if len(events) > _MAX_EVENTS_PER_STEP:
                raise RuntimeError(f"HopperPlant.step: more than {_MAX_EVENTS_PER_STEP} events in the step from t = {start_time!r} s "
                                   f"(the last: {kind} at t = {event_time!r} s, body height {y!r} m); the motion has left what "
                                   f"the model describes")
        if state.in_contact and self._overlap(state.body_height, state.motor_angle, ground_height) >= bottom_overlap - _SURFACE_BAND:
            bottomed = True
        self.state = state if state.time == start_time + h else state._replace(time=start_time + h)
        self._last_inputs = (tau_a, ground_height, ground_compliance)
        self._bottomed_in_last_step = bottomed
        self._stance_peak_force = peak
        return events

    # -- outputs ---------------------------------------------------------------------------
    def outputs(self) -> PlantOutputs:
        """The interface outputs for the current state and the inputs of the last step."""
        p = self.parameters
        s = self.state
        tau_a, ground_height, ground_compliance = self._last_inputs
        stiffness = self._effective_stiffness(ground_compliance)
        overlap = self._overlap(s.body_height, s.motor_angle, ground_height)
        if s.in_contact:
            force = stiffness * max(overlap, 0.0)
            rate = stiffness / p.spring_stiffness * (-s.body_velocity + self._rho * s.motor_velocity)
            toe = ground_height - force * ground_compliance
        else:
            force = rate = 0.0
            toe = ground_height - overlap
        deflection = force / p.spring_stiffness
        actuator = p.actuator_rest_length + self._rho * s.motor_angle
        torque = self._rho * force if p.motor_locked else tau_a
        energy = (
            0.5 * p.body_mass * s.body_velocity**2
            + p.body_mass * p.gravity * s.body_height
            + 0.5 * self._rotor_inertia * s.motor_velocity**2
            + 0.5 * force * deflection
            + 0.5 * force * force * ground_compliance
        )
        # In PlantOutputs' field order, made by tuple.__new__ (a sixth of the time of a call with
        # keywords, and this runs at every step of every run).
        return _make_outputs(PlantOutputs, (
            s.body_height, s.body_velocity, s.motor_angle, s.motor_velocity,
            deflection,  # spring_deflection
            rate,  # spring_deflection_rate
            force,  # spring_force
            toe,  # toe_height
            s.in_contact,
            torque,  # applied_motor_torque
            0.0 if p.motor_locked else tau_a * s.motor_velocity,  # motor_power
            force * rate,  # spring_power
            self._bottomed_in_last_step or deflection >= p.spring_rest_length,  # spring_bottomed
            force * ground_compliance,  # ground_deflection
            energy,  # mechanical_energy
            s.motor_work,
            actuator,  # actuator_length
            not 0.0 <= actuator <= p.actuator_max_length,  # actuator_out_of_travel
            s.body_height < ground_height,  # body_below_ground
            max(self._stance_peak_force, force),  # stance_peak_force
        ))
