"""The reproduction's judgements of the predictive law, on measurements made by hand.

Each target is evaluated on both sides of its bound, the largest rejecting step on sweeps that
stop rejecting at a known step, and the physical limits on numbers chosen so that the answers
come out round (worked here, not taken from the code).
"""

from types import SimpleNamespace

import numpy as np
import pytest

from cosim.reproduction.targets import StepPoint, evaluate_targets, largest_rejecting_step, physical_limits
from cosim.result import SimulationResult

TIME = np.linspace(0.0, 1.0, 11)


def result(height_offset=0.0, torque=1.0):
    return SimulationResult(TIME, {"plant.body_height": 0.3 + height_offset + 0 * TIME, "plant.spring_force": 0 * TIME,
                                   "controller.motor_torque": np.where(TIME > 0.5, -torque, 0.5 * torque)})


def metrics(deviation=1.0, apexes=(0.3, 0.3), phase=0.0, peaks=(100.0,), work=(0.0, 0.0)):
    hops = [SimpleNamespace(apex_height=a, peak_force=p) for a, p in zip(apexes, list(peaks) * len(apexes))]
    return SimpleNamespace(max_body_error_mm=deviation, hops=hops, last_apex_phase_shift_ms=phase,
                           motor_positive_work=work[0], motor_negative_work=work[1])


def runs(**measured):
    """Every law's runs at the bound's good side, with ``measured`` replacing a key's runs."""
    good = {"undisturbed": (result(), metrics(work=(0.004, -0.004))),
            "drop": (result(), metrics(deviation=9.0, apexes=(0.25, 0.3015), phase=-1.5, peaks=(105.0,))),
            "soft": (result(), metrics(deviation=9.0))}
    return {key: {**good, **measured.get(key, {})} for key in ("new_1ms", "new_4ms", "thesis_1ms")}


def judged(all_runs):
    passive = result()
    return {t.name: t for t in evaluate_targets(all_runs, passive, nominal_peak=100.0, apex_height=0.3, torque_limit=2.0)}


def test_every_target_is_met_on_the_good_side_of_its_bound():
    targets = judged(runs())
    assert len(targets) == 12 and all(t.met_1ms and t.beats_thesis_4ms for t in targets.values())
    drop = {name.split(": ")[1]: t.new_1ms for name, t in targets.items() if name.startswith("drop")}
    assert drop == {"max CoM deviation from the nominal [mm]": 9.0,
                    "largest |apex - y0| after a disturbed hop [mm]": pytest.approx(1.5),  # the first hop is not disturbed
                    "|phase of the last apex| [ms]": 1.5, "peak toe force / F*_pk [1]": 1.05,
                    "largest commanded torque / limit [1]": 0.5}
    assert targets["undisturbed: |W+| + |W-| of the motor [J]"].new_1ms == pytest.approx(0.008)
    assert targets["undisturbed: max |y - y_passive| [mm]"].new_1ms == 0.0


@pytest.mark.parametrize("scenario, runs_1ms, name", [
    ("undisturbed", (result(height_offset=0.00011), metrics()), "undisturbed: max |y - y_passive| [mm]"),
    ("undisturbed", (result(), metrics(work=(0.006, -0.005))), "undisturbed: |W+| + |W-| of the motor [J]"),
    ("drop", (result(), metrics(deviation=10.5)), "drop: max CoM deviation from the nominal [mm]"),
    ("soft", (result(), metrics(apexes=(0.3, 0.3021))), "soft: largest |apex - y0| after a disturbed hop [mm]"),
    ("soft", (result(), metrics(phase=-2.5)), "soft: |phase of the last apex| [ms]"),
    ("drop", (result(), metrics(peaks=(111.0,))), "drop: peak toe force / F*_pk [1]"),
    ("soft", (result(torque=2.2), metrics()), "soft: largest commanded torque / limit [1]"),
])
def test_each_target_is_missed_just_past_its_bound_and_only_that_one(scenario, runs_1ms, name):
    targets = judged(runs(new_1ms={scenario: runs_1ms}))
    assert [n for n, t in targets.items() if not t.met_1ms] == [name]
    # The 4 ms run is compared with the thesis law at 1 ms, not with the bound.
    worse = judged(runs(new_4ms={scenario: runs_1ms}))
    assert [n for n, t in worse.items() if not t.beats_thesis_4ms] == [name]
    assert all(t.met_1ms for t in worse.values())


def point(step, drop=True, soft=True):
    return StepPoint(step, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 100.0, 100.0, drop, soft)


def test_the_largest_rejecting_step_is_below_the_first_step_that_fails_either_disturbance():
    assert largest_rejecting_step([point(8e-3), point(1e-3), point(4e-3, soft=False), point(2e-3)]) == 2e-3
    assert largest_rejecting_step([point(2e-3, drop=False), point(1e-3)]) == 1e-3
    assert largest_rejecting_step([point(1e-3, drop=False), point(2e-3)]) is None
    assert largest_rejecting_step([]) is None
    assert point(1e-3).as_dict()["drop_rejected"] is True


def test_the_physical_limits_of_a_missed_drop_target():
    """rho = 1/10 m, tau 10 N.m, J 0.1 kg.m2: the leg accelerates at 10 m/s2 and weighs 10 kg at
    the toe. With no gravity and no touchdown speed the toe closes 5 cm in sqrt(2 0.05 / 10) = 0.1 s."""
    parameters = SimpleNamespace(output_radius=1.0, gear_ratio=10.0, motor_torque_limit=10.0, rotor_inertia=0.1,
                                 force_cap_ratio=1.5)
    nominal = SimpleNamespace(gravity=0.0, touchdown_speed=0.0, peak_force=200.0, stance_duration=0.2,
                              touchdown_time=lambda n: 0.3 if n == 2 else None)
    time = np.round(np.arange(0.0, 1.0, 0.01), 10)
    desired = np.where((time >= 0.35) & (time < 0.45), 300.0, 100.0)  # 10 samples at the cap in the stance
    desired[(time >= 0.7) & (time < 0.8)] = 300.0  # at the cap after the stance: not counted
    drop_result = SimulationResult(time, {"controller.desired_force": desired})
    drop_metrics = SimpleNamespace(hops=[SimpleNamespace(touchdown_lag=0.0), SimpleNamespace(touchdown_lag=0.042)])
    limits = physical_limits(drop_result, drop_metrics, nominal, parameters)
    assert limits == {"search_delay_ms": pytest.approx(42.0), "fastest_search_ms": pytest.approx(100.0),
                      "leg_acceleration": pytest.approx(10.0), "leg_mass": pytest.approx(10.0),
                      "time_at_cap_ms": pytest.approx(100.0), "force_cap": 300.0}
    one_hop = physical_limits(drop_result, SimpleNamespace(hops=drop_metrics.hops[:1]), nominal, parameters)
    assert np.isnan(one_hop["search_delay_ms"])
