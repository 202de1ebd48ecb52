"""The adaptive law: the predictive law on what the robot measures, not on what it was told.

The predictive law (:mod:`controller.predictive`) dead-reckons the body from the measured force
over its nominal mass, and takes any positive deflection for stance. On a robot whose mass,
spring or force sensor differ from the model the body estimate drifts a few centimetres per hop
and the law drives the actuator out of its travel. This law puts estimators in front of it that
read only the four measurements, the law's clock and its step, and start from the nominal model:

- **Force offset and noise** (:class:`FlightReading`): in flight the spring is unloaded, so the
  mean of the measured deflection is the sensor's offset and its spread the sensor's noise. The
  law starts in flight (at rest at the apex), so it knows both before the first touchdown.
- **Contact** with hysteresis: touchdown when the corrected deflection exceeds
  ``contact_sigmas`` standard deviations of the noise, liftoff when it falls below
  ``release_sigmas`` of them; with no noise both are zero, the predictive law's test.
- **Body state by hops** (:func:`stance_mass`, :func:`flight_velocities`): ballistic in flight;
  at a touchdown, when the toe finds the ground it left (within ``ground_change``), the flight's
  duration and the leg lengths at both ends give the body's velocity and height; in stance the
  measured force integrated from the touchdown state with the estimated mass.
- **Mass per measured force** (:func:`stance_mass`): what the body's motion over one stance says
  the mass over the force gain is: the leg lengths at touchdown and liftoff give the body's
  displacement over the stance on any ground (the toe is unloaded at both ends), the touchdown
  velocity and the twice-integrated force give what the displacement should have been. A spring
  10 % softer than the model reads as a body 10 % heavier, which is what the law needs: the plan
  is the nominal profile times the estimate over the nominal mass.
- **Rotor inertia** (:class:`InertiaEstimate`): in flight the motor is a free inertia, so each
  step's velocity change against the torque held over it measures J.
- **Actuator travel** (:mod:`controller.travel_guard`): the motor velocity the law commands is
  limited so that braking at the torque limit stops it ``travel_margin`` inside the actuator's
  travel.

The estimators are pure functions and small records in :mod:`controller.estimators`; this module
is the law that wires them to the predictive law and keeps their memory.

Every estimate is an output (:class:`AdaptiveOutput`) and part of :class:`AdaptiveMemory`, which
an FMU saves and restores together with the predictive law's memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .estimators import NO_SUMS, FlightReading, InertiaEstimate, ballistic, flight_velocities, solve_stance_fit, stance_fit
from .model import check_numbers
from .predictive import PredictiveControllerParameters, PredictiveForceController, PredictiveMemory, force_integrals
from .travel_guard import torque_bounds

__all__ = ["AdaptiveControllerParameters", "AdaptiveForceController", "AdaptiveMemory", "AdaptiveOutput"]

_POSITIVE = ("contact_sigmas", "offset_samples", "mass_prior_samples", "compliance_prior", "ground_change", "actuator_max_length",
             "inertia_prior_samples", "rephase_after")
_NON_NEGATIVE = ("force_noise", "release_sigmas", "travel_margin", "mass_memory_samples", "launch_margin", "deadband_sigmas")
# A stance shorter than this share of the nominal one (a noise spike taken for a touchdown) does
# not update the mass, a flight shorter than this share of the nominal one measures no velocity,
# and mass estimates outside this ratio of the nominal are refused.
_SHORTEST_STANCE_SHARE = 0.3
_MASS_RATIO_BOUNDS = (0.5, 2.0)
# The stances the mass's prior counts at most (beyond, the estimate keeps following slow changes).
_MEMORY_STANCES = 10
# The height residual one sample of the stance fit is weighted against [m]: the deflection's
# noise and the encoder's resolution are a few 1e-5 m.
_FIT_NOISE = 1.0e-4
_INERTIA_RATIO_BOUNDS = (0.2, 5.0)
# The law starts at rest at the apex, so the first this share of the nominal fall is flight
# whatever the force sensor reads: the offset is learnt there before any contact is judged.
_CERTAIN_FLIGHT_SHARE = 0.5
# The deflection a contact is fed with when the hysteresis holds it through a noisy zero [m].
_LEAST_CONTACT_DEFLECTION = 1.0e-12


@dataclass(frozen=True)
class AdaptiveControllerParameters(PredictiveControllerParameters):
    """The predictive law's parameters (:class:`~controller.predictive.PredictiveControllerParameters`:
    its nominal model is where every estimate starts) and the estimators' settings.

    Parameters
    ----------
    force_noise : float
        Least standard deviation of the force measurement's noise the contact thresholds assume
        [N]; the law measures the noise in flight and uses the larger.
    contact_sigmas : float
        A touchdown is a corrected force above this many standard deviations of the noise [1].
    release_sigmas : float
        A liftoff is a corrected force below this many standard deviations of the noise [1];
        the gap to ``contact_sigmas`` is the hysteresis.
    offset_samples : int
        The offset and the noise are the mean and the spread of the last this many flight
        samples (all of them until there are this many) [1].
    mass_prior_samples : float
        Weight of the mass the first stance starts from, in samples of the nominal stance's
        largest moment [1]; each stance since adds ``mass_memory_samples``, so the estimate
        averages over the stances, and the first one (the model's mass, least sure) gives way fast.
    mass_memory_samples : float
        See ``mass_prior_samples`` [1].
    compliance_prior : float
        Ground compliance of one standard deviation in the prior of a rigid ground [m/N].
    ground_change : float
        A touchdown whose toe is this far from the ground the hopper left is on another ground
        [m]: its flight then measures nothing, the body goes on ballistic.
    actuator_max_length : float
        Longest actuator the robot has (the plant's travel is 0 to this) [m].
    travel_margin : float
        The commanded motor velocity is limited so that the actuator stops this far inside its
        travel [m].
    launch_margin : float
        A rising body whose energy would carry it this far above the nominal apex (over the
        ground it stands on, where that is higher than the model's) is released: the toe is
        unloaded whatever the plan asks [m].
    deadband_sigmas : float
        The CoM loop ignores height errors within this many standard deviations of the
        measured deflection noise (what the body estimate is uncertain by; zero with ideal
        sensors) [1].
    rephase_after : float
        A touchdown further than this from the gait's nominal one moves the gait's clock so
        that it is on time [s]; the 5 cm drop lands 18 ms late, inside it.
    inertia_prior_samples : float
        Weight of the nominal rotor inertia in its estimate, in flight samples of full torque [1].
    """

    force_noise: float = 0.0
    contact_sigmas: float = 5.0
    release_sigmas: float = 2.0
    offset_samples: int = 1000
    mass_prior_samples: float = 1.0e-4
    mass_memory_samples: float = 20.0
    compliance_prior: float = 1.0e-4
    ground_change: float = 0.004
    actuator_max_length: float = 0.30
    travel_margin: float = 0.005
    launch_margin: float = 0.01
    deadband_sigmas: float = 4.0
    rephase_after: float = 0.04
    inertia_prior_samples: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_numbers(self, _POSITIVE, _NON_NEGATIVE, integers=("offset_samples", "measurement_delay_steps"))
        if self.release_sigmas > self.contact_sigmas:
            raise ValueError(f"AdaptiveControllerParameters.release_sigmas ({self.release_sigmas!r}) must not exceed "
                             f"contact_sigmas ({self.contact_sigmas!r})")
        if self.measurement_delay_steps != 0:
            raise ValueError("AdaptiveControllerParameters.measurement_delay_steps must be 0: the adaptive law dates "
                             f"its measurements at the communication point (Gauss-Seidel), got {self.measurement_delay_steps!r}")


class LoadedSample(NamedTuple):
    """A stance sample the sensor's noise cannot have made: time [s], offset-corrected force
    [N] and rate [N/s], the force's integrals since the touchdown [N.s], [N.s2], and the motor's
    angle [rad] and velocity [rad/s]. A liftoff is dated from its line."""

    time: float
    force: float
    force_rate: float
    impulse: float
    moment: float
    motor_angle: float
    motor_velocity: float


_NO_LOAD = LoadedSample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class AdaptiveMemory(NamedTuple):
    """What the estimators remember between samples (besides the predictive law's memory).

    Attributes
    ----------
    sample_time : float
        Time of the last committed sample [s], NaN before the first.
    offset : FlightReading
        Force-sensor offset and noise, in deflection [m].
    contact : bool
        Stance at the last sample.
    phase_time : float
        Touchdown (in stance) or liftoff (in flight) instant the body state is carried from [s];
        0 at the start, the release from the apex.
    phase_height, phase_velocity : float
        Body state at ``phase_time`` [m], [m/s].
    phase_leg : float
        Unloaded leg length at ``phase_time`` [m], NaN before the first liftoff.
    ground : float
        Ground height where the toe was last unloaded [m] (0 at the start: the model's ground).
    impulse, moment : float
        Measured force integrated once [N.s] and twice [N.s2] since the touchdown.
    force, force_rate : float
        Offset-corrected force [N] and its rate [N/s] at the last sample.
    mass : float
        Mass per measured force [kg]: the stance's running estimate in stance.
    compliance : float
        Ground compliance per measured force [m/N] of the last stance's fit.
    stance_mass : float
        The estimate the stance started from [kg].
    sums : tuple of float
        The stance's least-squares sums (:func:`stance_fit`).
    stances : int
        Stances the mass was estimated from.
    inertia : InertiaEstimate
        Rotor inertia sums.
    motor_velocity : float
        At the last sample [rad/s]: the next sample's inertia step (with the torque held since,
        the predictive law's memory).
    loaded : LoadedSample
        The last sample of the stance whose force was above the touchdown threshold.
    clock_shift : float
        How far the gait's clock runs behind the law's [s] (``rephase_after``).
    """

    sample_time: float
    offset: FlightReading
    contact: bool
    phase_time: float
    phase_height: float
    phase_velocity: float
    phase_leg: float
    ground: float
    impulse: float
    moment: float
    force: float
    force_rate: float
    mass: float
    compliance: float
    stance_mass: float
    sums: tuple
    stances: int
    inertia: InertiaEstimate
    motor_velocity: float
    loaded: LoadedSample
    clock_shift: float


class AdaptiveOutput(NamedTuple):
    """What the law returns for one sample: the predictive law's outputs and the estimates.

    Attributes
    ----------
    motor_torque, desired_force, mode, body_height_estimate, body_velocity_estimate, series_stiffness_estimate
        As :class:`~controller.predictive.PredictiveOutput` (the body state from the estimators).
    mass_estimate : float
        Mass per measured force [kg].
    force_offset_estimate : float
        Force-sensor offset [N].
    reflected_inertia_estimate : float
        I = J G**2 [kg.m2].
    contact_estimate : int
        1 in stance, 0 in flight, after the hysteresis.
    ground_height_estimate : float
        Where the toe was last unloaded [m].
    ground_compliance_estimate : float
        The ground's give per measured newton in the last stance's fit [m/N].
    """

    motor_torque: float
    desired_force: float
    mode: int
    body_height_estimate: float
    body_velocity_estimate: float
    series_stiffness_estimate: float
    mass_estimate: float
    force_offset_estimate: float
    reflected_inertia_estimate: float
    contact_estimate: int
    ground_height_estimate: float
    ground_compliance_estimate: float


class AdaptiveForceController:
    """The adaptive law (see the module docstring): estimators in front of the predictive law.

    Call :meth:`evaluate` with the measurements of a communication point (any number of times:
    it changes nothing), then :meth:`advance` once the step from that point is taken.

    Parameters
    ----------
    parameters : AdaptiveControllerParameters, optional
        Defaults are the project's.
    """

    def __init__(self, parameters: AdaptiveControllerParameters | None = None) -> None:
        self.parameters = p = parameters if parameters is not None else AdaptiveControllerParameters()
        self.law = PredictiveForceController(p)
        self.nominal = self.law.nominal
        self._rho = p.output_radius / p.gear_ratio
        self._least_noise = p.force_noise / p.spring_stiffness
        self._unloaded_leg = p.spring_rest_length + p.actuator_rest_length
        self._certain_flight = _CERTAIN_FLIGHT_SHARE * self.nominal.fall_time
        self._shortest_flight = _SHORTEST_STANCE_SHARE * 2.0 * self.nominal.fall_time
        # The stance fit's scales: the nominal stance's largest moment (int (t_lo - t) F dt over
        # the whole stance, m times the displacement the force makes) [N.s2], and the prior of a
        # rigid ground [N2].
        nominal = self.nominal
        self._moment_scale = p.body_mass * (nominal.touchdown_speed * nominal.stance_duration
                                            + p.gravity * nominal.stance_duration**2 / 2.0)
        self._compliance_weight = (_FIT_NOISE / p.compliance_prior) ** 2
        self._mass_bounds = tuple(bound * p.body_mass for bound in _MASS_RATIO_BOUNDS)
        self._inertia_bounds = tuple(bound * p.rotor_inertia for bound in _INERTIA_RATIO_BOUNDS)
        self._pending: tuple[float, AdaptiveMemory] | None = None
        self.memory = self.initial_memory()

    def initial_memory(self) -> AdaptiveMemory:
        """At rest at the apex y0 at t = 0 above the model's ground, the nominal model."""
        p = self.parameters
        inertia = InertiaEstimate.prior(p.rotor_inertia, p.motor_torque_limit * p.initial_hold, p.inertia_prior_samples)
        return AdaptiveMemory(math.nan, FlightReading(0.0, 0.0, 0), False, 0.0, p.initial_body_height, 0.0, math.nan, 0.0,
                              0.0, 0.0, 0.0, 0.0, p.body_mass, 0.0, p.body_mass, NO_SUMS, 0, inertia, 0.0, _NO_LOAD, 0.0)

    def restore(self, memory: AdaptiveMemory, law_memory: PredictiveMemory) -> None:
        """Go back to a saved :attr:`memory` and the predictive law's."""
        memory = AdaptiveMemory(*memory)
        # The records inside may come back as plain tuples (a serialized FMU state).
        self.memory = memory._replace(offset=FlightReading(*memory.offset), inertia=InertiaEstimate(*memory.inertia),
                                      loaded=LoadedSample(*memory.loaded), sums=tuple(memory.sums))
        self.law.restore(law_memory)
        self._pending = None

    def _leg(self, motor_angle: float) -> float:
        """Unloaded leg length for a motor angle [m]."""
        return self._unloaded_leg + self._rho * motor_angle

    # -- the body, hop by hop ------------------------------------------------------------------
    def _touchdown(self, memory: AdaptiveMemory, time: float, force: float, force_rate: float, motor_angle: float,
                   motor_velocity: float) -> AdaptiveMemory:
        """The phase state at a touchdown seen at ``time`` (the toe loaded since the crossing)."""
        p, g = self.parameters, self.parameters.gravity
        earliest = memory.sample_time if not math.isnan(memory.sample_time) else time
        crossing = time - force / force_rate if force_rate > 0.0 else time
        crossing = min(max(crossing, earliest), time)
        leg = self._leg(motor_angle - motor_velocity * (time - crossing))
        height, velocity = ballistic(memory.phase_height, memory.phase_velocity, crossing - memory.phase_time, g)
        if abs(height - leg - memory.ground) < p.ground_change:
            # The ground it left: the leg's length fixes the height, and the flight's duration
            # the velocity (the first fall, from the known apex, has it exactly already).
            height = memory.ground + leg
            if not math.isnan(memory.phase_leg) and crossing - memory.phase_time > self._shortest_flight:
                velocity = flight_velocities(crossing - memory.phase_time, memory.phase_leg, leg, g)[1]
        span = time - crossing
        return memory._replace(phase_time=crossing, phase_height=height, phase_velocity=velocity, phase_leg=leg,
                               ground=height - leg, impulse=force * span / 2.0, moment=force * span * span / 6.0,
                               stance_mass=memory.mass, sums=NO_SUMS)

    def _fitted(self, state: AdaptiveMemory, time: float, force: float, loaded_leg: float) -> AdaptiveMemory:
        """``state`` with the sample at ``time`` in its stance fit, and the mass that fit gives."""
        p, g = self.parameters, self.parameters.gravity
        carried = ballistic(state.phase_height, state.phase_velocity, time - state.phase_time, g)[0]
        sums = stance_fit(state.sums, state.moment, force, state.ground + loaded_leg - carried)
        weight = self._moment_scale**2 * (p.mass_prior_samples + p.mass_memory_samples * min(state.stances, _MEMORY_STANCES))
        mass, compliance = solve_stance_fit(sums, state.stance_mass, weight, self._compliance_weight)
        low, high = self._mass_bounds
        return state._replace(sums=sums, mass=min(max(mass, low), high), compliance=max(compliance, 0.0))

    def _liftoff(self, memory: AdaptiveMemory, time: float, force: float, force_rate: float, motor_angle: float,
                 motor_velocity: float, hold: float) -> AdaptiveMemory:
        """The phase state at a liftoff seen at ``time``: the stance's fit closed at the crossing."""
        g = self.parameters.gravity
        if force > 0.0 and force_rate < 0.0:
            # Released above zero, still unloading: the force falls on its line to the crossing,
            # at most a hold on.
            delta = time - memory.sample_time
            piece, piece_moment = force_integrals(delta, memory.force, memory.force_rate, force, force_rate)
            impulse, moment = memory.impulse + piece, memory.moment + memory.impulse * delta + piece_moment
            span = min(force / -force_rate, hold)
            angle, velocity, crossing = motor_angle, motor_velocity, time + span
        else:
            # Unloaded since a crossing on the line from the last clearly loaded sample: what the
            # samples since read may be the sensor's noise about zero, the motor already moving.
            loaded = memory.loaded
            reach = time - loaded.time
            span = min(loaded.force / -loaded.force_rate, reach) if loaded.force_rate < 0.0 else 0.0
            impulse, moment, force = loaded.impulse, loaded.moment, loaded.force
            angle, velocity, crossing = loaded.motor_angle, loaded.motor_velocity, loaded.time + span
        impulse, moment = impulse + force * span / 2.0, moment + impulse * span + force * span * span / 3.0
        leg = self._leg(angle + velocity * span)
        state = memory._replace(impulse=impulse, moment=moment)
        stances = memory.stances
        if crossing - memory.phase_time > _SHORTEST_STANCE_SHARE * self.nominal.stance_duration:
            state, stances = self._fitted(state, crossing, 0.0, leg), stances + 1
        else:
            state = state._replace(mass=memory.stance_mass)  # a noise spike: it measured nothing
        height = state.ground + leg
        velocity = memory.phase_velocity - g * (crossing - memory.phase_time) + impulse / state.mass
        return state._replace(phase_time=crossing, phase_height=height, phase_velocity=velocity, phase_leg=leg,
                              impulse=0.0, moment=0.0, stances=stances, sums=NO_SUMS)

    def _rephased(self, touchdown: float, shift: float) -> float:
        """The gait clock's shift after a touchdown at ``touchdown`` [s]: unchanged, unless the
        touchdown is more than ``rephase_after`` away from the nominal one of the gait's clock;
        then the clock is moved so that this touchdown is on time.

        A hopper that lands far off its schedule (a slow motor on a terrain that changes every
        hop) cannot be pulled back to it in one stance; following the schedule anyway holds the
        toe on the ground through a nominal flight and then throws the body.
        """
        nominal = self.nominal
        late = (touchdown - shift - nominal.fall_time) % nominal.period
        late = late - nominal.period if late > nominal.period / 2.0 else late
        return shift + late if abs(late) > self.parameters.rephase_after else shift

    def _body(self, memory: AdaptiveMemory, time: float, contact: bool) -> tuple[float, float]:
        """Body height [m] and velocity [m/s] at ``time`` from the phase state."""
        g = self.parameters.gravity
        height, velocity = ballistic(memory.phase_height, memory.phase_velocity, time - memory.phase_time, g)
        if contact:
            height, velocity = height + memory.moment / memory.mass, velocity + memory.impulse / memory.mass
        return height, velocity

    # -- the law -------------------------------------------------------------------------------
    def evaluate(self, time: float, spring_deflection: float, spring_deflection_rate: float, motor_angle: float,
                 motor_velocity: float) -> AdaptiveOutput:
        """The torque to hold from ``time`` over the coming step, for these measurements.

        Parameters
        ----------
        time : float
            [s], the controller's clock (0 at the release from the apex).
        spring_deflection, spring_deflection_rate : float
            x [m], x' [m/s], as measured (offset and noise included).
        motor_angle, motor_velocity : float
            theta [rad], theta' [rad/s].

        Returns
        -------
        AdaptiveOutput
        """
        p, memory, law = self.parameters, self.memory, self.law
        k, hold = p.spring_stiffness, law.memory.hold
        first = math.isnan(memory.sample_time)
        was_contact = memory.contact
        deflection = spring_deflection - memory.offset.mean
        noise = max(memory.offset.noise, self._least_noise)
        threshold = (p.release_sigmas if was_contact else p.contact_sigmas) * noise
        contact = deflection > threshold and time > self._certain_flight
        offset, inertia = memory.offset, memory.inertia
        if not contact and not was_contact and not first:
            # Two flight samples in a row: the spring is unloaded, the reading is the offset, and
            # the motor was a free inertia over the step between them.
            offset = offset.update(spring_deflection, p.offset_samples)
            impulse = law.memory.torque * (time - memory.sample_time)
            if impulse != 0.0:
                inertia = inertia.update(impulse, motor_velocity - memory.motor_velocity)
        force, force_rate = k * deflection, k * spring_deflection_rate
        if contact and not was_contact:
            state = self._touchdown(memory, time, force, force_rate, motor_angle, motor_velocity)
            state = state._replace(clock_shift=self._rephased(state.phase_time, memory.clock_shift))
            state = self._fitted(state, time, force, self._leg(motor_angle) - deflection)
        elif was_contact and not contact:
            state = self._liftoff(memory, time, force, force_rate, motor_angle, motor_velocity, hold)
        elif contact:
            delta = time - memory.sample_time
            piece, piece_moment = force_integrals(delta, memory.force, memory.force_rate, force, force_rate)
            state = memory._replace(impulse=memory.impulse + piece, moment=memory.moment + memory.impulse * delta + piece_moment)
            state = self._fitted(state, time, force, self._leg(motor_angle) - deflection)
        else:
            state = memory
        if contact and deflection > p.contact_sigmas * noise:
            state = state._replace(loaded=LoadedSample(time, force, force_rate, state.impulse, state.moment, motor_angle,
                                                       motor_velocity))
        height, velocity = self._body(state, time, contact)
        low, high = self._inertia_bounds
        rotor_inertia = min(max(inertia.value, low), high)
        law.use_model(state.mass, rotor_inertia)
        law.ignore_errors_below(p.deadband_sigmas * noise, 0.0)
        fed = (max(deflection, _LEAST_CONTACT_DEFLECTION), spring_deflection_rate) if contact else (0.0, 0.0)
        bounds = self._travel_bounds(fed[0] * k, motor_angle, motor_velocity, rotor_inertia, hold)
        # Energy enough for the apex already: a body launched higher would land harder than any
        # stance of the plan expects, so the toe is unloaded.
        apex = height + velocity * velocity / (2.0 * p.gravity)
        release = contact and velocity > 0.0 and apex > p.initial_body_height + max(state.ground, 0.0) + p.launch_margin
        # The series stiffness from the stance's fit of the ground's give: a least-squares over the
        # stance so far, where the predictive law's force over travel takes one sample's noise.
        series = 1.0 / (1.0 / k + state.compliance)
        gait_time = time - state.clock_shift
        out = law.evaluate(gait_time, *fed, motor_angle, motor_velocity, body=(height, velocity), torque_bounds=bounds,
                           release=release, series_stiffness=series)
        self._pending = (time, state._replace(sample_time=time, offset=offset, contact=contact, force=force,
                                              force_rate=force_rate, inertia=inertia, motor_velocity=motor_velocity))
        return AdaptiveOutput(out.motor_torque, out.desired_force, out.mode, height, velocity, out.series_stiffness_estimate,
                              state.mass, k * offset.mean, rotor_inertia * p.gear_ratio**2, int(contact), state.ground,
                              state.compliance)

    def _travel_bounds(self, force: float, motor_angle: float, motor_velocity: float, rotor_inertia: float,
                       hold: float) -> tuple[float, float]:
        """The travel guard's torque bounds for this law's actuator (:func:`controller.travel_guard.torque_bounds`)."""
        p = self.parameters
        return torque_bounds(force, motor_angle, motor_velocity, rotor_inertia, hold, self._rho, p.actuator_rest_length,
                             p.actuator_max_length, p.travel_margin, p.motor_torque_limit)

    def advance(self, time: float, step_size: float) -> None:
        """Commit the sample evaluated at ``time`` and hold the next torque for ``step_size`` [s].

        Raises
        ------
        ValueError
            If the law was not evaluated at ``time``, or the step is not a finite number > 0.
        """
        if self._pending is None or self._pending[0] != time:
            raise ValueError(f"AdaptiveForceController.advance: no evaluation at time {time!r} to commit")
        self.law.advance(time - self._pending[1].clock_shift, step_size)
        self.memory = self._pending[1]
        self._pending = None
