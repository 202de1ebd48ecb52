"""The locked-motor plant against the analytic passive hopper (docs/physics.md sections 2 and 4).

Tolerances: the stepper evaluates closed forms and solves event times analytically, so its
error is round-off: about 1e-15 relative per step, a few 1e-12 after thousands of steps. The
docs/physics.md values are printed to 7 significant digits, so they are checked to half a unit of the
last digit shown; the stepper is checked against our own closed forms to 1e-9.
"""

import math

import pytest

from controller import NominalHopper
from ground import GroundModel, scenario
from plant import HopperPlant, PlantParameters

NOMINAL = NominalHopper()
T = NOMINAL.period


def run_passive(schedule_name: str, step_size: float, stop_time: float, **plant_options):
    plant = HopperPlant(PlantParameters(motor_locked=True, **plant_options))
    ground = GroundModel(scenario(schedule_name))
    steps = int(round(stop_time / step_size))
    events, energies = [], []
    for n in range(steps):
        out = plant.outputs()
        surface = ground.update(n * step_size, out.in_contact, out.toe_height)
        new = plant.step(step_size, 0.0, surface.height, surface.compliance)
        events += new
        energies.append(plant.outputs().mechanical_energy)
    return plant, events, energies


def times(events, kind):
    return [e.time for e in events if e.kind == kind]


def test_nominal_constants_match_model_md():
    assert NOMINAL.fall_time == pytest.approx(0.1256989, abs=5e-8)
    assert NOMINAL.touchdown_speed == pytest.approx(1.233106, abs=5e-7)
    assert NOMINAL.stance_duration == pytest.approx(0.1149335, abs=5e-8)
    assert NOMINAL.period == pytest.approx(0.3663312, abs=5e-8)
    assert NOMINAL.peak_force == pytest.approx(500.1928, abs=5e-5)
    assert NOMINAL.minimum_body_height == pytest.approx(0.09998, abs=5e-6)
    assert NOMINAL.stance_impulse == pytest.approx(35.94, abs=5e-3)


@pytest.mark.parametrize("step_size", [1e-2, 1e-3, 1e-4])
def test_undisturbed_events_match_analytic(step_size):
    _, events, _ = run_passive("undisturbed", step_size, 3 * T + 0.01)
    touchdowns, liftoffs, apexes = times(events, "touchdown"), times(events, "liftoff"), times(events, "apex")
    assert len(touchdowns) == len(liftoffs) == 3 and len(apexes) == 3
    for hop in range(3):
        assert touchdowns[hop] == pytest.approx(NOMINAL.touchdown_time(hop + 1), abs=1e-12)
        assert liftoffs[hop] - touchdowns[hop] == pytest.approx(NOMINAL.stance_duration, abs=1e-12)
        assert apexes[hop] == pytest.approx((hop + 1) * T, abs=1e-12)
    for event in events:
        if event.kind == "apex":
            assert event.body_height == pytest.approx(0.2275, abs=1e-12)
        if event.kind == "touchdown":
            assert event.body_velocity == pytest.approx(-NOMINAL.touchdown_speed, abs=1e-12)


def test_peak_force_and_minimum_height():
    plant = HopperPlant(PlantParameters(motor_locked=True))
    plant.step(NOMINAL.fall_time + 0.5 * NOMINAL.stance_duration, 0.0, 0.0, 0.0)
    out = plant.outputs()
    assert out.spring_force == pytest.approx(NOMINAL.peak_force, abs=1e-9)
    assert out.body_height == pytest.approx(NOMINAL.minimum_body_height, abs=1e-13)
    assert out.body_velocity == pytest.approx(0.0, abs=1e-11)


def test_energy_drift_below_1e_9_joule_over_ten_hops():
    _, events, energies = run_passive("undisturbed", 1e-3, 10 * T)
    assert len(times(events, "touchdown")) == 10
    assert max(energies) - min(energies) < 1e-9
    assert energies[0] == pytest.approx(10 * 9.81 * 0.2275, abs=1e-9)


@pytest.mark.parametrize("step_size", [1e-2, 1e-3, 1e-4])
def test_drop_hop_peak_stance_and_lag(step_size):
    plant, events, energies = run_passive("drop", step_size, 3 * T)
    touchdowns, liftoffs, apexes = times(events, "touchdown"), times(events, "liftoff"), times(events, "apex")
    # The drop hop: a 12.75 cm fall onto y_g = -0.05.
    v = math.sqrt(2 * 9.81 * 0.1275)
    w = math.sqrt(1e3)
    x_st = 9.81 / w**2
    stance = (math.pi + 2 * math.atan2(x_st, v / w)) / w
    assert liftoffs[1] - touchdowns[1] == pytest.approx(stance, abs=1e-12)
    assert stance == pytest.approx(0.1116, abs=5e-5)
    lag = apexes[1] - 2 * T
    assert lag == pytest.approx(2 * (math.sqrt(2 * 0.1275 / 9.81) - NOMINAL.fall_time) + stance - NOMINAL.stance_duration, abs=1e-12)
    assert lag == pytest.approx(0.06772, abs=5e-6)
    # Back on ground 0 the third stance is nominal again, shifted by the lag.
    assert touchdowns[2] == pytest.approx(NOMINAL.touchdown_time(3) + lag, abs=1e-12)
    assert max(energies) - min(energies) < 1e-9


def test_drop_peak_force():
    v = math.sqrt(2 * 9.81 * 0.1275)
    w = math.sqrt(1e3)
    x_st = 9.81 / w**2
    peak = 1e4 * (x_st + math.hypot(x_st, v / w))
    assert peak == pytest.approx(607.8, abs=0.05)
    # Step to the first liftoff plus a little, then, on the lowered ground, to the instant of
    # maximum compression: touchdown + (pi/2 + phi)/w.
    liftoff = NOMINAL.fall_time + NOMINAL.stance_duration
    plant = HopperPlant(PlantParameters(motor_locked=True))
    plant.step(liftoff + 0.01, 0.0, 0.0, 0.0)
    touchdown = liftoff + NOMINAL.fall_time + math.sqrt(2 * 0.1275 / 9.81)
    bottom = touchdown + (math.pi / 2 + math.atan2(x_st, v / w)) / w
    events = plant.step(bottom - plant.state.time, 0.0, -0.05, 0.0)
    assert [e.kind for e in events] == ["apex", "touchdown"]
    assert events[1].time == pytest.approx(touchdown, abs=1e-12)
    assert plant.outputs().spring_force == pytest.approx(peak, abs=1e-9)


@pytest.mark.parametrize("step_size", [1e-2, 1e-3, 1e-4])
def test_soft_hops_peak_stance_and_lag(step_size):
    _, events, energies = run_passive("soft", step_size, 3 * T + 0.2)
    touchdowns, liftoffs, apexes = times(events, "touchdown"), times(events, "liftoff"), times(events, "apex")
    w = math.sqrt(1.0 / (1e-4 + 1e-4) / 10.0)
    x_st = 9.81 / w**2
    stance = (math.pi + 2 * math.atan2(x_st, NOMINAL.touchdown_speed / w)) / w
    assert stance == pytest.approx(0.1711, abs=5e-5)
    for hop in (1, 2):
        assert liftoffs[hop] - touchdowns[hop] == pytest.approx(stance, abs=1e-12)
    lag_per_hop = stance - NOMINAL.stance_duration
    assert lag_per_hop == pytest.approx(0.05614, abs=5e-6)
    assert apexes[1] - 2 * T == pytest.approx(lag_per_hop, abs=1e-12)
    assert apexes[2] - 3 * T == pytest.approx(2 * lag_per_hop, abs=1e-12)
    peak = 5000.0 * (x_st + math.hypot(x_st, NOMINAL.touchdown_speed / w))
    assert peak == pytest.approx(390.8, abs=0.05)
    assert max(energies) - min(energies) < 1e-9


def test_apex_height_stays_nominal_in_every_scenario():
    for name in ("undisturbed", "drop", "soft"):
        _, events, _ = run_passive(name, 1e-3, 3 * T + 0.25)
        heights = [e.body_height for e in events if e.kind == "apex"]
        assert len(heights) >= 3
        assert heights == pytest.approx([0.2275] * len(heights), abs=1e-12)


def test_results_do_not_depend_on_the_step_length():
    stop = 3 * T + 0.05  # no event on the end point, where round-off decides in or out
    reference = None
    for steps in (1, 7, 110, 1099, 10990, 33333):
        plant = HopperPlant(PlantParameters(motor_locked=True))
        events = []
        for _ in range(steps):
            events += plant.step(stop / steps, 0.0, 0.0, 0.0)
        summary = (plant.state.body_height, plant.state.body_velocity, [(e.kind, e.time) for e in events])
        if reference is None:
            reference = summary
            continue
        assert summary[0] == pytest.approx(reference[0], abs=1e-9)
        assert summary[1] == pytest.approx(reference[1], abs=1e-9)
        assert [k for k, _ in summary[2]] == [k for k, _ in reference[2]]
        assert [t for _, t in summary[2]] == pytest.approx([t for _, t in reference[2]], abs=1e-9)
