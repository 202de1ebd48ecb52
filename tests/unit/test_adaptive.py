"""The adaptive law: its estimators against analytic cases, then the law on robots that differ
from its model.

The analytic cases are built here from first principles (a ballistic flight, a stance of known
impulse and moment, a free inertia, a noise of known spread); none imports the estimator it checks
to build its expected values.
"""

import math
import random

import numpy as np
import pytest
from support.physics_loop import run_adaptive, run_predictive

from controller import AdaptiveControllerParameters, AdaptiveForceController, NominalHopper, PredictiveControllerParameters
from controller.estimators import FlightReading, InertiaEstimate, flight_velocities, solve_stance_fit, stance_fit
from ground import random_terrain, scenario
from plant import PlantParameters
from plant.sensors import ChannelErrors, SensorParameters

H = 1e-3
T = NominalHopper().period
G = 9.81
# The box's sensors: 0.5 N of noise on the force and +1 N of offset (1e-4 m of deflection at
# 10 kN/m), a 4096-count encoder.
NOISY = SensorParameters(channels={"spring_deflection": ChannelErrors(offset=1e-4, noise=5e-5)}, encoder_counts=4096)


def test_it_reads_only_what_the_robot_measures():
    """Its module imports only its siblings in the controller package (nothing of the plant, the
    ground, the master or the FMUs), and its entry point takes the clock and the four measurements."""
    import ast
    import inspect
    from pathlib import Path

    import controller.adaptive as module
    import controller.estimators as estimators
    import controller.travel_guard as guard

    for part, expected in ((module, {"estimators", "model", "predictive", "travel_guard"}), (estimators, set()), (guard, set())):
        tree = ast.parse(Path(part.__file__).read_text())
        siblings = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level == 1}
        assert siblings == expected, (part.__name__, siblings)
        absolute = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        absolute |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level == 0}
        assert absolute <= {"__future__", "math", "dataclasses", "typing"}, (part.__name__, absolute)
    assert list(inspect.signature(AdaptiveForceController.evaluate).parameters) == [
        "self", "time", "spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"]


# -- estimators against analytic cases ---------------------------------------------------------
def test_a_flight_of_known_duration_gives_its_velocities():
    """A body leaving at 1.3 m/s with a 0.15 m leg lands T later with a 0.16 m leg on the same
    ground: y_td - y_lo = 0.01 m = v T - g T**2 / 2 fixes T, and the estimator gives v back."""
    v_lo, rise = 1.3, 0.01
    duration = (v_lo + math.sqrt(v_lo**2 - 2 * G * rise)) / G  # the later root: rising then falling to +1 cm
    liftoff, touchdown = flight_velocities(duration, 0.15, 0.15 + rise, G)
    assert liftoff == pytest.approx(v_lo, rel=1e-12)
    assert touchdown == pytest.approx(-math.sqrt(v_lo**2 - 2 * G * rise), rel=1e-12)


def test_a_stance_of_known_impulse_gives_the_mass_and_the_grounds_give():
    """Samples of a stance where the height the leg measures is exactly M/m + c F (the moment M of
    the force over the mass, and the ground's give): the fit returns m and c, whatever the prior,
    once the samples outweigh it."""
    mass, compliance = 12.3, 4e-5
    sums = (0.0,) * 5
    for s in np.linspace(0.0, 0.12, 121):
        force = 500.0 * math.sin(math.pi * s / 0.12)  # a half sine [N]
        # Its moment int_0^s (s - u) F(u) du, closed form.
        w = math.pi / 0.12
        moment = 500.0 * (s / w - math.sin(w * s) / w**2)
        sums = stance_fit(sums, moment, force, moment / mass + compliance * force)
    fitted_mass, fitted_compliance = solve_stance_fit(sums, 10.0, 1e-6, 1e-6)
    assert fitted_mass == pytest.approx(mass, rel=1e-6)
    assert fitted_compliance == pytest.approx(compliance, rel=1e-4)
    # With no samples the prior comes back, and a strong prior holds against the data.
    assert solve_stance_fit((0.0,) * 5, 10.0, 1.0, 1.0) == (10.0, 0.0)
    assert solve_stance_fit(sums, 10.0, 1e9, 1.0)[0] == pytest.approx(10.0, rel=1e-3)


def test_an_offset_seen_in_flight_is_the_mean_and_the_noise_its_spread():
    draws = random.Random(3)
    reading = FlightReading(0.0, 0.0, 0)
    values = [1e-4 + 5e-5 * draws.gauss(0.0, 1.0) for _ in range(4000)]
    for value in values[:800]:
        reading = reading.update(value, 1000)
    assert reading.count == 800
    assert reading.mean == pytest.approx(np.mean(values[:800]), rel=1e-9)
    assert reading.noise == pytest.approx(np.std(values[:800]), rel=1e-9)
    # Past the window it forgets: an offset that moves to -1e-4 is followed.
    for value in values[800:]:
        reading = reading.update(value - 2e-4, 1000)
    assert reading.count == 1000 and reading.mean == pytest.approx(-1e-4, abs=1e-5)


def test_a_free_inertia_is_measured_from_its_velocity_steps():
    """J = 2e-3 kg.m2 driven by torques of either sign: dw = u / J for each impulse u."""
    inertia = 2e-3
    estimate = InertiaEstimate.prior(3.36e-3, 25.0 * H, 1.0)
    assert estimate.value == pytest.approx(3.36e-3, rel=1e-12)
    for torque in np.linspace(-25.0, 25.0, 41):
        estimate = estimate.update(torque * H, torque * H / inertia)
    assert estimate.value == pytest.approx(inertia, rel=0.05)


# -- the law ----------------------------------------------------------------------------------
def _steps(periods: float) -> int:
    return int(periods * T / H)


def _apexes(run) -> np.ndarray:
    y = run["body_height"]
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    return y[i]


def _valid(run) -> bool:
    return not any(run[flag].any() for flag in ("spring_bottomed", "actuator_out_of_travel", "body_below_ground"))


@pytest.mark.parametrize("name", ["undisturbed", "drop", "soft"])
def test_on_its_nominal_robot_it_keeps_the_predictive_laws_numbers(name):
    """Ideal sensors, the model's robot: every estimate stays at the model and the CoM follows the
    nominal hopper as closely as the predictive law's (within 1 % of its deviation, and the
    targets: 0.1 mm undisturbed, 11.6 mm in the drop, 1.1 mm on soft ground)."""
    nominal = NominalHopper()
    adaptive = run_adaptive(PlantParameters(), scenario(name), AdaptiveControllerParameters(), H, _steps(3))
    predictive = run_predictive(PlantParameters(), scenario(name), PredictiveControllerParameters(), H, _steps(3))
    deviation = np.abs(adaptive["body_height"] - nominal.body_height_array(adaptive["time"])).max()
    before = np.abs(predictive["body_height"] - nominal.body_height_array(predictive["time"])).max()
    assert deviation <= {"undisturbed": 1e-4, "drop": 11.6e-3, "soft": 1.1e-3}[name]
    assert deviation <= max(1.01 * before, 1e-5)
    # The first stance's fit starts from few samples (0.02 % off at most), then settles.
    assert np.abs(adaptive["mass_estimate"] - 10.0).max() < 5e-3
    assert abs(adaptive["mass_estimate"][-1] - 10.0) < 1e-3
    assert np.abs(adaptive["force_offset_estimate"]).max() == 0.0


@pytest.mark.parametrize("plant, mass_per_force", [
    (dict(body_mass=11.0), 11.0),
    (dict(spring_stiffness=9000.0), 10.0 / 0.9),  # a softer spring reads as a heavier body
    (dict(body_mass=9.0, spring_stiffness=11000.0, reflected_inertia=2.0), 9.0 / 1.1),
])
def test_it_measures_the_robot_it_stands_on(plant, mass_per_force):
    """After the first stance the mass per measured force is the robot's, the offset the sensor's
    and the reflected inertia the motor's; the body estimate follows the body to a millimetre, and
    from the 5th hop on the apex is within 2 mm of y0."""
    run = run_adaptive(PlantParameters(**plant), scenario("undisturbed"), AdaptiveControllerParameters(), H, _steps(12), NOISY)
    after_first = run["time"] > 0.5
    assert np.abs(run["mass_estimate"][after_first] / mass_per_force - 1.0).max() < 3e-3
    assert run["force_offset_estimate"][-1] == pytest.approx(1.0, abs=0.05)
    assert run["reflected_inertia_estimate"][-1] == pytest.approx(plant.get("reflected_inertia", 1.0), rel=0.1)
    assert np.abs(run["body_height_estimate"] - run["body_height"]).max() < 1e-3
    assert _valid(run)
    assert np.abs(_apexes(run)[4:] - 0.2275).max() < 2e-3


def test_the_noise_does_not_make_the_gait_jitter():
    """The CoM loop would turn the body estimate's noise (a few hundredths of a millimetre) into a
    velocity change each stance; its dead band, sized to the measured noise, keeps the hop period
    on the nominal robot behind noisy sensors within 0.6 ms of nominal from the 5th hop on (the
    apex times interpolated between samples; 1.4 ms without the band, 0.3 ms with it)."""
    noisy = SensorParameters(channels={"spring_deflection": ChannelErrors(offset=1e-4, noise=5e-5)}, encoder_counts=4096, seed=2)
    run = run_adaptive(PlantParameters(), scenario("undisturbed"), AdaptiveControllerParameters(), H, int(12.0 / H), noisy)
    y, t = run["body_height"], run["time"]
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    shift = 0.5 * (y[i - 1] - y[i + 1]) / (y[i - 1] - 2 * y[i] + y[i + 1])
    periods = np.diff(t[i] + shift * H)[4:]
    assert np.abs(periods - T).max() < 0.6e-3


def test_the_flights_measure_the_velocity_the_stances_integrate():
    """At each touchdown on the ground it left, the flight's duration and the leg lengths give the
    body's velocity anew, so the errors of the stances' integration do not carry on: over four
    noise seeds the apex from the 5th hop on stays within 0.65 mm of y0 (0.45 to 0.53 mm; 0.75 to
    0.99 mm with the velocity carried on from the liftoff instead)."""
    worst = 0.0
    for seed in range(4):
        noisy = SensorParameters(channels={"spring_deflection": ChannelErrors(offset=-1e-4, noise=5e-5)}, encoder_counts=4096, seed=seed)
        run = run_adaptive(PlantParameters(), scenario("undisturbed"), AdaptiveControllerParameters(), H, int(12.0 / H), noisy)
        worst = max(worst, np.abs(_apexes(run)[4:] - 0.2275).max())
    assert worst < 0.65e-3


def test_noise_in_flight_is_not_a_touchdown():
    """With 0.5 N of noise and no threshold a flight sample would read as stance about half the
    time; the measured noise sizes the threshold, so contact changes twice a hop, at the true
    touchdown and liftoff to within a sample."""
    run = run_adaptive(PlantParameters(), scenario("undisturbed"), AdaptiveControllerParameters(), H, _steps(10), NOISY)
    changes = np.flatnonzero(np.diff(run["contact_estimate"]))
    true_changes = np.flatnonzero(np.diff(run["in_contact"]))
    assert len(changes) == len(true_changes) == 20
    assert np.abs(changes - true_changes).max() <= 1


def test_the_hysteresis_keeps_a_slow_crossing_from_chattering():
    """2 N of noise sampled every 0.25 ms on soft ground: the force crosses a threshold in about
    one noise deviation per sample, so a single threshold would see contacts come and go; with the
    release two deviations above zero and the touchdown five, contact changes as often as the
    plant's (and a contact that does come and go within a sample measures nothing: no division
    by a zero flight)."""
    hold = 2.5e-4
    noisy = SensorParameters(channels={"spring_deflection": ChannelErrors(offset=1e-4, noise=2e-4)}, encoder_counts=4096)
    run = run_adaptive(PlantParameters(), scenario("soft"), AdaptiveControllerParameters(initial_hold=hold), hold, int(3 * T / hold), noisy)
    assert len(np.flatnonzero(np.diff(run["contact_estimate"]))) == len(np.flatnonzero(np.diff(run["in_contact"]))) == 6


def test_a_touchdown_right_after_a_liftoff_measures_no_flight():
    """A contact that ends and starts again at one instant (noise about a threshold) is no
    ballistic flight: the body goes on from the liftoff state instead of dividing by its zero
    duration."""
    law = AdaptiveForceController()
    lifted = law.memory._replace(sample_time=0.999, phase_time=1.0, phase_height=0.15, phase_velocity=1.2, phase_leg=0.15)
    state = law._touchdown(lifted, 1.0, 5.0, 0.0, 0.0, 0.0)
    assert state.phase_velocity == 1.2 and state.phase_time == 1.0


def test_a_predictive_law_on_the_same_robot_falls_and_this_one_does_not():
    """The issue's case: 10 % heavier body. The predictive law (nominal mass, dead reckoning)
    drives the actuator out of its travel within two hops; the adaptive law keeps hopping."""
    plant = PlantParameters(body_mass=11.0)
    adaptive = run_adaptive(plant, scenario("undisturbed"), AdaptiveControllerParameters(), H, _steps(6))
    assert _valid(adaptive)
    from plant import HopperPlant

    predictive = run_predictive(plant, scenario("undisturbed"), PredictiveControllerParameters(), H, _steps(6))
    lengths = 0.05 + 0.4 / 17.25 * predictive["motor_angle"]
    assert (lengths < 0.0).any() or (lengths > HopperPlant(plant).parameters.actuator_max_length).any()


def test_it_keeps_the_actuator_in_its_travel_on_random_terrain():
    """Seeded random terrain (+-5 cm, up to 1e-4 m/N) for 20 s: the travel limit keeps the actuator
    off its stops on a higher ground, and the launch limit unloads the toe of a body that already
    has the energy for its apex (without it seed 5 lands the body below the ground 7 s in)."""
    for seed in (0, 5, 60):
        run = run_adaptive(PlantParameters(), random_terrain(seed, 60), AdaptiveControllerParameters(), H, int(20.0 / H))
        assert _valid(run), seed


def test_a_slow_motor_on_random_terrain_moves_the_gaits_clock():
    """1.8 times the model's reflected inertia: the leg cannot make up a touchdown 40 ms
    or more off the schedule within a stance, so the law moves the gait's clock to the touchdown
    instead; without that (rephase_after = 10 s) each of these seeds ends physically invalid."""
    for seed in (0, 3):
        run = run_adaptive(PlantParameters(reflected_inertia=1.8), random_terrain(seed, 60), AdaptiveControllerParameters(), H,
                           int(20.0 / H))
        assert _valid(run), seed


def test_parameters_are_checked_and_the_jacobi_dating_refused():
    with pytest.raises(ValueError, match="release_sigmas"):
        AdaptiveControllerParameters(release_sigmas=6.0)
    with pytest.raises(ValueError, match="measurement_delay_steps must be 0"):
        AdaptiveControllerParameters(measurement_delay_steps=1)
    with pytest.raises(ValueError, match="offset_samples must be > 0"):
        AdaptiveControllerParameters(offset_samples=0)


def test_evaluate_changes_nothing_until_advance():
    law = AdaptiveForceController()
    first = law.evaluate(0.0, 0.0, 0.0, 0.0, 0.0)
    again = law.evaluate(0.0, 0.0, 0.0, 0.0, 0.0)
    assert first == again
    with pytest.raises(ValueError, match="no evaluation at time 0.5"):
        law.advance(0.5, H)
    law.advance(0.0, H)
    assert law.memory.sample_time == 0.0
