"""A force controller designed for the hold: the predictive law (beyond the thesis).

The thesis law (:mod:`controller.force`) is a continuous-time law sampled and held; at a 1 ms
hold it moves the undisturbed hopper 7.4 mm away from the passive one. This law is written for
the sample-and-hold from the start, and it uses only what the robot measures (spring deflection
and rate, motor angle and velocity), its own clock and the step it is stepped with.

Three layers, from the inside out (the README explains them with numbers):

1. **Hold prediction.** In stance the leg overlap ``d`` obeys ``d'' = -W^2 d + g + (rho/J) tau``
   with ``W^2 = k_e (1/m + rho^2/J)``, exactly, for a held torque. The law picks the torque whose
   predicted motor velocity at the *end* of the hold equals the command, so the hold itself
   causes no error. In flight the motor is a free inertia.
2. **Force-rate loop.** The commanded actuator rate is ``rho theta' = v + F_dot_ref / k_e``: the
   body velocity ``v`` plus the spring rate wanted. ``F_dot_ref`` is the plan's rate plus a
   correction of the force error that is linear for small errors and, for large ones, the
   fastest rate from which the torque left can still stop the force at its target one hold late
   (no overshoot at a late touchdown). Before the toe finds the ground the same loop extends
   the leg: the search is the force loop with the force still zero, as fast as the motor allows.
   ``k_e`` is the series stiffness of leg and ground, estimated in each stance from the measured
   force against the leg's own travel (soft ground halves it).
3. **Centre-of-mass loop.** The body's state is dead-reckoned from the measured force (Newton's
   law from the known initial apex, the force integrated exactly for a cubic between samples).
   Inside the nominal stance window a slow PD on the error against the nominal trajectory adds a
   correction, bounded, to the nominal force profile; the plan is capped below the nominal peak
   times ``force_cap_ratio``. This is what makes up the impulse lost while searching.

Outside the nominal stance window and out of contact, a retract loop returns the motor to
theta0. The law has memory (the dead-reckoned body state, the last sample, the touchdown leg
coordinate, a liftoff latch, the ground it left, the hold period and the torque held), all of
it in :class:`PredictiveMemory`, so an FMU can save and restore it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .force import FLIGHT_MODE, FORCE_MODE
from .model import NominalModelParameters, check_numbers

__all__ = ["PredictiveControllerParameters", "PredictiveForceController", "PredictiveOutput", "PredictiveMemory", "force_integrals"]

_POSITIVE = ("motor_torque_limit", "force_bandwidth", "com_bandwidth", "retract_bandwidth", "loop_gain_per_step",
             "authority_share", "initial_hold")
_NON_NEGATIVE = ("correction_limit", "unload_force", "touch_force")
# The stiffness estimate needs this much leg travel and force to be trusted [m], [N]; below,
# the leg spring alone (the stiffest case, so the loop never pushes harder than planned).
_ESTIMATE_MIN_TRAVEL = 2.0e-3
_ESTIMATE_MIN_FORCE = 20.0
# Height the toe must have risen above the ground it left before the retract may extend the
# leg faster than the body rises [m].
_TOE_CLEARANCE = 0.01
# Softest series stiffness the estimate may report, as a share of k (c_g up to 4/k).
_ESTIMATE_MIN_SHARE = 0.2


def _outside(error: float, band: float) -> float:
    """``error`` less the dead band ``band`` on either side (0 inside it)."""
    if band == 0.0:
        return error
    return math.copysign(max(abs(error) - band, 0.0), error)


def force_integrals(delta: float, fa: float, ra: float, fb: float, rb: float) -> tuple[float, float]:
    """The impulse [N.s] and moment [N.s2] of a force over ``delta`` seconds between two samples.

    The force is the cubic through both samples' force ``fa``, ``fb`` [N] and rate ``ra``, ``rb``
    [N/s], integrated exactly: the impulse is its integral, the moment the integral of the
    impulse so far (what the force adds to a body's velocity and position, times its mass).
    Across a touchdown or a liftoff inside the interval the force is zero up to (from) the
    instant where the line through the loaded sample's force and rate crosses zero, and that
    line beyond.
    """
    if fa <= 0.0 < fb and rb > 0.0 and fb < rb * delta:
        # Touchdown inside the interval: no force until the line back from this sample
        # reaches zero, tau_c before it.
        tau = fb / rb
        return fb * tau / 2.0, fb * tau * tau / 6.0
    if fb <= 0.0 < fa and ra < 0.0 and fa < -ra * delta:
        # Liftoff inside the interval: the force falls on the line from the last sample.
        tau = fa / -ra
        return fa * tau / 2.0, delta * fa * tau / 2.0 - fa * tau * tau / 6.0
    impulse = delta * (fa + fb) / 2.0 + delta * delta * (ra - rb) / 12.0
    moment = delta * delta * (7.0 * fa + 3.0 * fb) / 20.0 + delta**3 * (ra / 20.0 - rb / 30.0)
    return impulse, moment


@dataclass(frozen=True)
class PredictiveControllerParameters(NominalModelParameters):
    """Nominal model (:class:`~controller.model.NominalModelParameters`: m, g, k, l_s, l_a, y0
    (where the body estimate starts, at rest), theta0, r, G, I (the law predicts with
    J = I / G**2), tau_lim (also what the force loop counts on to stop the force)), limits and
    loop settings of the predictive law.

    Parameters
    ----------
    force_bandwidth : float
        Force-loop bandwidth for small errors [Hz]. The default, 80 Hz, is the best of the
        reproduction's sweep; at a 1 ms hold it is also where ``loop_gain_per_step`` takes over.
    com_bandwidth : float
        Centre-of-mass PD bandwidth (critically damped) [Hz]; 2.5 Hz is the best of the
        reproduction's sweep (faster over-corrects the drop, slower leaves it for later hops).
    force_cap_ratio : float
        The plan never asks more than this times the nominal peak force [1].
    correction_limit : float
        Largest correction the CoM loop adds to the nominal force [N].
    authority_share : float
        Share of the force acceleration the torque limit allows that the force loop plans
        with, in (0, 1] [1].
    unload_force : float
        When the plan reaches zero in the second half of the window the loop aims this far
        below zero, so the toe leaves in finite time [N].
    touch_force : float
        A toe that finds the ground before the nominal stance window is held on it with this
        force, so that it keeps the contact without pushing the body off its path [N].
    retract_bandwidth : float
        Flight retract loop bandwidth [Hz].
    loop_gain_per_step : float
        The force and retract loops' gain times the hold is kept at or below this, so a long
        hold slows them instead of making them unstable [1].
    initial_hold : float
        The hold assumed for the first step, before a step was taken [s]; afterwards the law
        uses the last step it was stepped with.
    measurement_delay_steps : int
        0 when the measurements of a communication point arrive at that point (Gauss-Seidel with
        the plant first), 1 when they arrive one step late (Jacobi, or a container FMU that steps
        its parts in parallel): the law then predicts them to the present over the torque it
        held, and dates its body estimate right.
    """

    force_bandwidth: float = 80.0
    com_bandwidth: float = 2.5
    force_cap_ratio: float = 1.06
    correction_limit: float = 100.0
    authority_share: float = 0.8
    unload_force: float = 50.0
    touch_force: float = 5.0
    retract_bandwidth: float = 30.0
    loop_gain_per_step: float = 0.5
    initial_hold: float = 1.0e-3
    measurement_delay_steps: int = 0

    def __post_init__(self) -> None:
        check_numbers(self, _POSITIVE, _NON_NEGATIVE, integers=("measurement_delay_steps",))
        if self.authority_share > 1.0:
            raise ValueError(f"PredictiveControllerParameters.authority_share must be <= 1, got {self.authority_share!r}")
        if self.measurement_delay_steps not in (0, 1):
            raise ValueError(f"PredictiveControllerParameters.measurement_delay_steps must be 0 or 1, got {self.measurement_delay_steps!r}")
        if self.force_cap_ratio < 1.0:
            raise ValueError(f"PredictiveControllerParameters.force_cap_ratio must be >= 1, got {self.force_cap_ratio!r}")


class PredictiveMemory(NamedTuple):
    """Everything the law remembers between samples (an FMU saves and restores this).

    Attributes
    ----------
    sample_time : float
        Time of the last committed sample [s], NaN before the first.
    spring_deflection, spring_deflection_rate : float
        x [m], x' [m/s] at that sample.
    body_height, body_velocity : float
        Dead-reckoned body state at that sample [m], [m/s].
    touchdown_leg : float
        rho theta - y at the current stance's touchdown [m], NaN in flight.
    lifted_hop : int
        Index of the period whose stance window already saw a liftoff (no second search), -1 none.
    hold : float
        Hold period the next torque is computed for [s].
    liftoff_toe : float
        Estimated toe height at the last liftoff, where the ground was [m], NaN before one.
    torque : float
        The torque output at the last sample [N.m]: held until the next, it is what a delayed
        measurement is predicted over.
    """

    sample_time: float
    spring_deflection: float
    spring_deflection_rate: float
    body_height: float
    body_velocity: float
    touchdown_leg: float
    lifted_hop: int
    hold: float
    liftoff_toe: float
    torque: float


class PredictiveOutput(NamedTuple):
    """What the law returns for one sample.

    Attributes
    ----------
    motor_torque : float
        Saturated torque to hold over the coming step [N.m].
    desired_force : float
        The plan's force for the end of the hold, nominal profile plus CoM correction, >= 0 [N].
    mode : int
        ``FORCE_MODE`` (1) or ``FLIGHT_MODE`` (0).
    body_height_estimate, body_velocity_estimate : float
        Dead-reckoned body state at this sample [m], [m/s].
    series_stiffness_estimate : float
        Leg-plus-ground stiffness the loop uses [N/m] (k out of contact).
    """

    motor_torque: float
    desired_force: float
    mode: int
    body_height_estimate: float
    body_velocity_estimate: float
    series_stiffness_estimate: float


class PredictiveForceController:
    """The predictive sampled force-control law (see the module docstring).

    Call :meth:`evaluate` with the measurements of a communication point (any number of times:
    it changes nothing), then :meth:`advance` once the step from that point is taken.

    Parameters
    ----------
    parameters : PredictiveControllerParameters, optional
        Defaults are the project's.
    """

    def __init__(self, parameters: PredictiveControllerParameters | None = None) -> None:
        self.parameters = p = parameters if parameters is not None else PredictiveControllerParameters()
        self.nominal = p.nominal()
        self._rho = p.output_radius / p.gear_ratio
        w = 2.0 * math.pi * p.com_bandwidth
        self._com_kp, self._com_kd = w * w, 2.0 * w
        self._force_gain = 2.0 * math.pi * p.force_bandwidth
        self._retract_gain = 2.0 * math.pi * p.retract_bandwidth
        self.use_model(p.body_mass, p.rotor_inertia)
        self.ignore_errors_below(0.0, 0.0)
        self._pending: tuple[float, PredictiveMemory] | None = None
        self.memory = self.initial_memory()

    def ignore_errors_below(self, height: float, velocity: float) -> None:
        """Let the CoM loop ignore errors smaller than the body estimate's own [m], [m/s].

        The loop corrects a height error of e with a velocity change of about its bandwidth times
        e within a stance; an estimate that is uncertain by e would move the body by that much
        each hop. The predictive law's estimate is exact on its model (no band); the adaptive
        law's is as good as the sensors, and it sets the band to that.
        """
        self._height_deadband, self._velocity_deadband = height, velocity

    def use_model(self, mass: float, rotor_inertia: float) -> None:
        """Predict and plan with this body mass and rotor inertia from now on.

        The parameters' nominal values are the default; an estimator (:mod:`controller.adaptive`)
        hands in what it measured. ``mass`` is the body mass *per measured force*: the measured
        force over it is the body's acceleration plus g, so a spring stiffer than the model reads
        as a lighter body. The plan asks for the nominal profile times ``mass`` over the nominal
        mass: the nominal hopper's accelerations on this body.

        Parameters
        ----------
        mass : float
            [kg], > 0.
        rotor_inertia : float
            J at the motor [kg.m2], > 0.
        """
        p = self.parameters
        self._mass, self._inertia = mass, rotor_inertia
        self._profile_scale = mass / p.body_mass
        # W^2 = k_e * this: the stance frequency of the leg overlap with the motor free.
        self._per_stiffness = 1.0 / mass + self._rho**2 / rotor_inertia
        self._force_cap = p.force_cap_ratio * self.nominal.peak_force * self._profile_scale

    def initial_memory(self) -> PredictiveMemory:
        """At rest at the apex y0 at t = 0, no sample taken yet."""
        p = self.parameters
        return PredictiveMemory(math.nan, 0.0, 0.0, p.initial_body_height, 0.0, math.nan, -1, p.initial_hold, math.nan, 0.0)

    def restore(self, memory: PredictiveMemory) -> None:
        """Go back to a saved :attr:`memory`."""
        self.memory = PredictiveMemory(*memory)
        self._pending = None

    # -- estimation --------------------------------------------------------------------------
    def body_state(self, time: float, spring_deflection: float, spring_deflection_rate: float) -> tuple[float, float]:
        """Dead-reckoned body height [m] and velocity [m/s] at ``time``.

        Between the last sample and this one the force is integrated by :func:`force_integrals`.
        """
        memory, p = self.memory, self.parameters
        delta = time - memory.sample_time
        if not delta > 0.0:  # also NaN: no sample yet
            return memory.body_height, memory.body_velocity
        k, m, g = p.spring_stiffness, self._mass, p.gravity
        impulse, moment = force_integrals(delta, k * memory.spring_deflection, k * memory.spring_deflection_rate,
                                          k * spring_deflection, k * spring_deflection_rate)
        velocity = memory.body_velocity + impulse / m - g * delta
        height = memory.body_height + memory.body_velocity * delta + moment / m - g * delta * delta / 2.0
        return height, velocity

    def _series_stiffness(self, force: float, leg: float, touchdown_leg: float) -> float:
        k = self.parameters.spring_stiffness
        travel = leg - touchdown_leg
        if math.isnan(touchdown_leg) or travel <= _ESTIMATE_MIN_TRAVEL or force <= _ESTIMATE_MIN_FORCE:
            return k
        return min(k, max(_ESTIMATE_MIN_SHARE * k, force / travel))

    # -- the law -----------------------------------------------------------------------------
    def _plan(self, time: float, window_time: float, in_window: bool, force: float, height: float,
              velocity: float) -> tuple[float, float]:
        """The plan's force [N] and rate [N/s] for the end of the hold."""
        nominal, p = self.nominal, self.parameters
        if not in_window:
            planned, rate = 0.0, 0.0
        else:
            scale = self._profile_scale
            planned = max(nominal.stance_force(window_time), 0.0) * scale
            rate = nominal.stance_force_rate(window_time) * scale
            height_error = _outside(height - nominal.body_height(time), self._height_deadband)
            velocity_error = _outside(velocity - nominal.body_velocity(time), self._velocity_deadband)
            correction = -self._mass * (self._com_kp * height_error + self._com_kd * velocity_error)
            # The error's rate: the velocity error, and the force error against the nominal now.
            correction_rate = -self._mass * self._com_kp * velocity_error - self._com_kd * (force - nominal.desired_force(time) * scale)
            if abs(correction) > p.correction_limit:
                correction, correction_rate = math.copysign(p.correction_limit, correction), 0.0
            planned, rate = planned + correction, rate + correction_rate
            if planned > self._force_cap:
                planned, rate = self._force_cap, 0.0
        return planned, rate

    def _window(self, t: float) -> tuple[int, float]:
        """The nominal period holding ``t`` and the time since its nominal touchdown [s]
        (negative before its stance window, beyond ``stance_duration`` after it)."""
        nominal = self.nominal
        period = math.floor(t / nominal.period)
        return period, t - period * nominal.period - nominal.fall_time

    def _contact_target(self, planned: float, rate: float, window_time: float) -> tuple[float, float]:
        """What a loaded toe aims at when the plan asks for no force."""
        if planned > 0.0:
            return planned, rate
        p = self.parameters
        # Aim below zero once past mid-stance (or after the window) so the toe leaves in finite
        # time; before, a toe that found the ground early is held on it with a touch force,
        # small enough to leave the body nearly ballistic.
        return (-p.unload_force if window_time > 0.5 * self.nominal.stance_duration else p.touch_force), 0.0

    def _predict(self, span: float, torque: float, deflection: float, deflection_rate: float, angle: float,
                 angular_velocity: float, height: float, velocity: float, stiffness: float) -> tuple:
        """Measurements and body state ``span`` seconds on, under ``torque`` held [SI units].

        In stance the leg overlap obeys d'' = -W^2 d + g + (rho/J) tau (exact while in
        contact; a liftoff inside the span leaves the toe unloaded); in flight the motor is a free
        inertia and the body falls (a touchdown inside the span is not foreseen).
        """
        p, rho, inertia, m, g = self.parameters, self._rho, self._inertia, self._mass, self.parameters.gravity
        tau = min(max(torque, -p.motor_torque_limit), p.motor_torque_limit)
        if deflection <= 0.0:
            angle += angular_velocity * span + tau * span * span / (2.0 * inertia)
            angular_velocity += tau * span / inertia
            height += velocity * span - g * span * span / 2.0
            return 0.0, 0.0, angle, angular_velocity, height, velocity - g * span
        k = p.spring_stiffness
        w2 = stiffness * self._per_stiffness
        w = math.sqrt(w2)
        c, sn = math.cos(w * span), math.sin(w * span)
        d0, r0 = k * deflection / stiffness, k * deflection_rate / stiffness
        drive = g + rho * tau / inertia
        overlap = d0 * c + r0 * sn / w + drive * (1.0 - c) / w2
        rate = -d0 * w * sn + r0 * c + drive * sn / w
        area = d0 * sn / w + r0 * (1.0 - c) / w2 + drive * (span - sn / w) / w2  # int_0^span d
        moment = d0 * (1.0 - c) / w2 + r0 * (span - sn / w) / w2 + drive * (span * span / 2.0 - (1.0 - c) / w2) / w2  # int int d
        angular = angular_velocity + (tau * span - rho * stiffness * area) / inertia
        angle += angular_velocity * span + (tau * span * span / 2.0 - rho * stiffness * moment) / inertia
        body_velocity = velocity + stiffness * area / m - g * span
        height += velocity * span + stiffness * moment / m - g * span * span / 2.0
        if overlap <= 0.0:
            return 0.0, 0.0, angle, angular, height, body_velocity
        ratio = stiffness / k
        return ratio * overlap, ratio * rate, angle, angular, height, body_velocity

    def _force_rate_command(self, error: float, force: float, stiffness: float, hold: float) -> float:
        """The correction of a force error [N] as a force rate [N/s]: linear for small errors,
        then the fastest rate from which the force still stops at its target."""
        p = self.parameters
        gain = min(self._force_gain, p.loop_gain_per_step / hold)
        w2 = stiffness * self._per_stiffness
        push = stiffness * self._rho * p.motor_torque_limit / self._inertia
        # The force acceleration the torque limit leaves, against the spring's own dynamics,
        # in the direction that stops the approach.
        if error >= 0.0:
            authority = p.authority_share * (push + w2 * force - stiffness * p.gravity)
        else:
            authority = p.authority_share * (push - w2 * force + stiffness * p.gravity)
        authority = max(authority, 1.0)
        # The fastest approach that still stops at the target when braking starts one hold
        # late: |e| = r h + r**2 / (2 a) solved for the rate r.
        stoppable = authority * (math.sqrt(hold * hold + 2.0 * abs(error) / authority) - hold)
        magnitude = min(gain * abs(error), stoppable)
        return math.copysign(magnitude, error)

    def _torque_for_velocity(self, target: float, motor_velocity: float, force: float, force_rate: float,
                             stiffness: float, contact: bool, hold: float) -> float:
        """The held torque [N.m] whose predicted motor velocity after ``hold`` is ``target``."""
        p, rho, inertia = self.parameters, self._rho, self._inertia
        if not contact:
            return inertia * (target - motor_velocity) / hold
        if force + force_rate * hold <= 0.0:
            # The toe leaves inside the hold: the spring torque falls to zero after F / |F'| and
            # the motor is free for the rest of it.
            impulse = 0.5 * force * min(force / -force_rate, hold) if force_rate < 0.0 else force * hold
            return inertia * (target - motor_velocity) / hold + rho * impulse / hold
        w2 = stiffness * self._per_stiffness
        w = math.sqrt(w2)
        sine = math.sin(w * hold) / w
        versine = (1.0 - math.cos(w * hold)) / w2
        overlap, overlap_rate = force / stiffness, force_rate / stiffness
        # theta'(h) = theta' + (tau h - rho k_e int_0^h d) / J, with int d linear in tau.
        free = motor_velocity - rho * stiffness * (overlap * sine + overlap_rate * versine + p.gravity * (hold - sine) / w2) / inertia
        per_torque = (hold - rho * rho * stiffness * (hold - sine) / (inertia * w2)) / inertia
        return (target - free) / per_torque

    def evaluate(self, time: float, spring_deflection: float, spring_deflection_rate: float, motor_angle: float,
                 motor_velocity: float, body: tuple[float, float] | None = None,
                 torque_bounds: tuple[float, float] | None = None, release: bool = False,
                 series_stiffness: float | None = None) -> PredictiveOutput:
        """The torque to hold from ``time`` over the coming step, for these measurements.

        Parameters
        ----------
        time : float
            [s], the controller's clock (0 at the release from the apex).
        spring_deflection, spring_deflection_rate : float
            x [m], x' [m/s].
        motor_angle, motor_velocity : float
            theta [rad], theta' [rad/s].
        body : (float, float), optional
            Body height [m] and velocity [m/s] at the measurements' time from an estimator of the
            caller's; by default they are dead-reckoned (:meth:`body_state`).
        torque_bounds : (float, float), optional
            Lowest and highest torque [N.m] the caller allows besides the saturation (the
            adaptive law keeps the actuator inside its travel with them).
        release : bool, optional
            Unload a loaded toe now, whatever the plan (the adaptive law's launch limit).
        series_stiffness : float, optional
            Leg-plus-ground stiffness in contact [N/m] from an estimator of the caller's; by
            default estimated from the force against the leg's travel since touchdown.

        Returns
        -------
        PredictiveOutput
        """
        p, nominal, memory = self.parameters, self.nominal, self.memory
        k, m, rho, hold = p.spring_stiffness, self._mass, self._rho, memory.hold
        measured = (spring_deflection, spring_deflection_rate, motor_angle, motor_velocity)
        # When the measurements are a step old, they are dated (for the body estimate) and
        # then predicted to the present over the torque held since (for the control).
        delay = hold if p.measurement_delay_steps and not math.isnan(memory.sample_time) else 0.0
        sampled = time - delay
        height, velocity = self.body_state(sampled, spring_deflection, spring_deflection_rate) if body is None else body
        sampled_height, sampled_velocity = height, velocity
        contact = spring_deflection > 0.0
        leg = rho * motor_angle - height
        touchdown_leg = memory.touchdown_leg
        if contact and math.isnan(touchdown_leg):
            touchdown_leg = leg - spring_deflection
        if not contact:
            touchdown_leg = math.nan
        if not contact:
            stiffness = k
        elif series_stiffness is None:
            stiffness = self._series_stiffness(k * spring_deflection, leg, touchdown_leg)
        else:
            stiffness = series_stiffness
        if delay > 0.0:
            (spring_deflection, spring_deflection_rate, motor_angle, motor_velocity, height,
             velocity) = self._predict(delay, memory.torque, *measured, height, velocity, stiffness)
            contact = spring_deflection > 0.0
        force, force_rate = k * spring_deflection, k * spring_deflection_rate
        # The references are those of the end of the hold: the torque acts over all of it.
        period, window_time = self._window(time + hold)
        in_window = 0.0 < window_time < nominal.stance_duration
        force_mode = contact or (in_window and memory.lifted_hop != period)
        leaving = False
        if force_mode:
            planned, planned_rate = self._plan(time, window_time, in_window, force, height, velocity)
            if contact:
                planned, planned_rate = self._contact_target(planned, planned_rate, window_time)
                if release:
                    planned, planned_rate = -p.unload_force, 0.0
                # The force at the end of the hold if the motor kept its velocity (the spring
                # and body alone, to second order).
                predicted = force + force_rate * hold - stiffness * (force / m - p.gravity) * hold * hold / 2.0
                error = planned - predicted
                # The toe leaves within the hold by itself: from here on it is the flight's.
                leaving = planned <= 0.0 and predicted <= 0.0
            else:
                # Out of contact the force at the end of the hold is unknown (the ground may be
                # where the nominal hopper finds it): the search starts only once the plan of
                # *now* asks for force that is not there.
                predicted = 0.0
                now = window_time - hold
                error = max(self._plan(time, now, 0.0 < now < nominal.stance_duration, force, height, velocity)[0], 0.0)
                planned_rate = max(planned_rate, 0.0) if planned > 0.0 else 0.0
            rate = planned_rate + self._force_rate_command(error, force, stiffness, hold)
            end_velocity = velocity + ((force + max(predicted, 0.0)) / (2.0 * m) - p.gravity) * hold
            target = (end_velocity + rate / stiffness) / rho
            mode = FORCE_MODE
        if leaving or not force_mode:
            planned = 0.0 if not force_mode else planned
            gain = min(self._retract_gain, p.loop_gain_per_step / hold)
            # theta'(h) = -gain (theta(h) - theta0), theta(h) from the mean of both velocities.
            target = -gain * (motor_angle + motor_velocity * hold / 2.0 - p.initial_motor_angle) / (1.0 + gain * hold / 2.0)
            mode = FORCE_MODE if leaving else FLIGHT_MODE
            toe = height - p.spring_rest_length - p.actuator_rest_length - rho * motor_angle
            if velocity > 0.0 and toe - memory.liftoff_toe < _TOE_CLEARANCE:
                # Rising off a ground the leg was shortened for: extend no faster than the body
                # rises, or the toe would strike it again.
                target = min(target, velocity / rho)
        torque = self._torque_for_velocity(target, motor_velocity, force, force_rate, stiffness, contact, hold)
        if torque_bounds is not None:
            torque = min(max(torque, torque_bounds[0]), torque_bounds[1])
        limit = p.motor_torque_limit
        torque = min(max(torque, -limit), limit)
        lifted, liftoff_toe = memory.lifted_hop, memory.liftoff_toe
        if memory.spring_deflection > 0.0 and not measured[0] > 0.0:
            liftoff_toe = sampled_height - p.spring_rest_length - p.actuator_rest_length - rho * measured[2]
            # A liftoff inside a window ends that window's stance: no second search.
            sampled_period, now = self._window(sampled)
            if 0.0 < now < nominal.stance_duration:
                lifted = sampled_period
        self._pending = (time, PredictiveMemory(sampled, measured[0], measured[1], sampled_height, sampled_velocity,
                                                touchdown_leg, lifted, hold, liftoff_toe, torque))
        return PredictiveOutput(torque, max(planned, 0.0), mode, height, velocity, stiffness)

    def advance(self, time: float, step_size: float) -> None:
        """Commit the sample evaluated at ``time`` and hold the next torque for ``step_size`` [s].

        Raises
        ------
        ValueError
            If the law was not evaluated at ``time`` (the memory would skip a sample), or the
            step is not a finite number > 0.
        """
        if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0.0):
            raise ValueError(f"PredictiveForceController.advance: step_size must be a finite number > 0, got {step_size!r}")
        if self._pending is None or self._pending[0] != time:
            raise ValueError(f"PredictiveForceController.advance: no evaluation at time {time!r} to commit")
        self.memory = self._pending[1]._replace(hold=float(step_size))
        self._pending = None
