"""The analysis helpers every study leans on, on inputs built by hand with known answers: the
errors against the reference, the physically invalid states, the sampled law's clock in the
reference, and the words of a verdict.

The studies and the reproduction reach these through worker processes and whole runs; here each
is called directly, so a wrong factor, a swapped column or an off-by-one sample fails a test.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.analysis.claims import gain_dependent_claims, verdict
from cosim.analysis.comparison import event_errors, trajectory_errors
from cosim.analysis.physical import CHECK_NAMES, invalid_durations, physical_warnings
from cosim.analysis.reference.sampled import SampledController, sample_times
from cosim.result import SimulationResult


def result(time, **columns) -> SimulationResult:
    return SimulationResult(np.asarray(time, dtype=float),
                            {name.replace("__", "."): np.asarray(values, dtype=float) for name, values in columns.items()})


# -- the errors against the reference ----------------------------------------------------------

def test_trajectory_errors_are_in_millimetres_and_newtons_on_the_cosimulations_grid():
    # The reference is linear on a coarser grid, so interpolating it onto the co-simulation's
    # grid is exact; the co-simulation is off by a known amount.
    reference = result([0.0, 0.5, 1.0], plant__body_height=[0.2, 0.25, 0.3], plant__spring_force=[0.0, 50.0, 100.0])
    t = np.linspace(0.0, 1.0, 101)
    cosim = result(t, plant__body_height=0.2 + 0.1 * t + 0.002, plant__spring_force=100.0 * t - 3.0)
    errors = trajectory_errors(cosim, reference)
    assert errors["max_body_error_mm"] == pytest.approx(2.0, rel=1e-9)
    assert errors["rms_body_error_mm"] == pytest.approx(2.0, rel=1e-9)
    assert errors["rms_force_error_N"] == pytest.approx(3.0, rel=1e-9)


def test_the_largest_body_error_counts_either_sign_and_the_rms_is_time_weighted():
    reference = result([0.0, 2.0], plant__body_height=[0.0, 0.0], plant__spring_force=[0.0, 0.0])
    # -5 mm for 1.5 s, then +1 mm for 0.5 s: max 5 mm; RMS sqrt((25 * 1.5 + 1 * 0.5) / 2) mm, which
    # the mean of the four samples' squares (13 mm2) would not give.
    t = np.array([0.0, 1.5 - 1e-9, 1.5, 2.0])
    cosim = result(t, plant__body_height=[-0.005, -0.005, 0.001, 0.001], plant__spring_force=[0.0, 0.0, 4.0, 4.0])
    errors = trajectory_errors(cosim, reference)
    assert errors["max_body_error_mm"] == pytest.approx(5.0)
    assert errors["rms_body_error_mm"] == pytest.approx(math.sqrt(19.0), rel=1e-6)
    assert errors["rms_force_error_N"] == pytest.approx(math.sqrt(4.0), rel=1e-6)


def hop(touchdown, liftoff, peak):
    return SimpleNamespace(touchdown_time=touchdown, liftoff_time=liftoff, peak_force=peak)


def test_event_errors_pair_the_hops_in_order_and_stop_at_the_shorter_list():
    cosim = SimpleNamespace(hops=[hop(0.1260, 0.20, 400.0), hop(0.4010, 0.48, 395.0), hop(0.70, math.nan, 380.0)])
    reference = SimpleNamespace(hops=[hop(0.1255, 0.2003, 401.5), hop(0.4000, 0.4795, 390.0)])
    errors = event_errors(cosim, reference)
    assert errors["max_touchdown_time_error_ms"] == pytest.approx(1.0)   # the second hop's
    assert errors["max_liftoff_time_error_ms"] == pytest.approx(0.5)     # the second hop's
    assert errors["max_peak_force_error_N"] == pytest.approx(5.0)
    assert errors["hop_count"] == [3, 2]


def test_event_errors_skip_a_liftoff_that_did_not_happen_and_say_nan_without_hops():
    errors = event_errors(SimpleNamespace(hops=[hop(0.1, math.nan, 10.0), hop(0.5, 0.601, 10.0)]),
                          SimpleNamespace(hops=[hop(0.1, 0.2, 10.0), hop(0.5, 0.6, 10.0)]))
    assert errors["max_liftoff_time_error_ms"] == pytest.approx(1.0) and errors["max_touchdown_time_error_ms"] == 0.0
    alone = event_errors(SimpleNamespace(hops=[hop(0.1, math.nan, 10.0)]), SimpleNamespace(hops=[hop(0.1, 0.2, 10.0)]))
    assert math.isnan(alone["max_liftoff_time_error_ms"])
    empty = event_errors(SimpleNamespace(hops=[]), SimpleNamespace(hops=[hop(0.1, 0.2, 10.0)]))
    assert all(math.isnan(empty[key]) for key in ("max_touchdown_time_error_ms", "max_liftoff_time_error_ms",
                                                  "max_peak_force_error_N"))
    assert empty["hop_count"] == [0, 1]


# -- physically invalid states ----------------------------------------------------------------

def flagged(**flags):
    t = np.arange(10) * 1e-3
    columns = {f"plant__{name}": flags.get(name, [0] * 10) for name in CHECK_NAMES}
    return result(t, **columns, plant__stance_peak_force=np.linspace(100, 1000, 10), plant__actuator_length=np.full(10, 0.31),
                  plant__motor_angle=np.full(10, 2.0), plant__body_height=np.full(10, -0.01), ground__ground_height=np.zeros(10))


def test_invalid_durations_sum_the_flagged_intervals_and_a_single_sample_counts_one_interval():
    spring = [0, 1, 1, 0, 0, 0, 1, 0, 0, 0]          # two episodes: 2 intervals and 1
    travel = [0, 0, 0, 0, 0, 0, 0, 0, 0, 1]          # flagged at the last sample only
    durations = invalid_durations(flagged(spring_bottomed=spring, actuator_out_of_travel=travel))
    assert durations["spring_bottomed"] == pytest.approx(3e-3)
    assert durations["actuator_out_of_travel"] == pytest.approx(1e-3)  # a raised flag is never 0 s
    assert durations["body_below_ground"] == 0.0


def test_invalid_durations_are_nan_for_a_result_without_the_flags():
    durations = invalid_durations(result([0.0, 1e-3], plant__body_height=[0.2, 0.2]))
    assert set(durations) == set(CHECK_NAMES) and all(math.isnan(v) for v in durations.values())


def test_physical_warnings_say_when_first_with_the_values_how_often_and_how_long():
    spring = [0, 0, 1, 1, 0, 1, 0, 0, 0, 0]
    below = [0, 0, 0, 0, 0, 0, 0, 1, 1, 1]
    messages = physical_warnings(flagged(spring_bottomed=spring, body_below_ground=below))
    assert messages == [
        "the leg spring bottomed out (compression reached its rest length) in the step ending at t = 0.002 s "
        "(plant.stance_peak_force = 300); 2 episode(s), 0.003 s in all",
        "the body went below the ground surface at t = 0.007 s (plant.body_height = -0.01, ground.ground_height = 0); "
        "1 episode(s), 0.002 s in all",
    ]
    assert physical_warnings(flagged()) == []


# -- the sampled law's clock in the reference --------------------------------------------------

def test_sample_times_are_the_masters_grid_inside_the_run():
    assert sample_times(1e-3, 0.0035) == pytest.approx([1e-3, 2e-3, 3e-3])
    assert sample_times(1e-3, 3e-3) == pytest.approx([1e-3, 2e-3])  # the stop time itself is no sample
    assert sample_times(4e-3, 1e-3) == []


@pytest.mark.parametrize("period", [0.0, -1e-3, math.nan, math.inf, "1e-3"])
def test_a_sampled_controller_refuses_a_period_that_is_not_a_positive_number(period):
    from controller import PredictiveControllerParameters

    with pytest.raises(ValueError, match="period must be a finite number > 0"):
        SampledController(PredictiveControllerParameters(), period)


def test_a_sampled_controller_reads_its_law_at_each_due_instant_only_and_holds_it():
    from controller import AdaptiveControllerParameters, AdaptiveForceController, PredictiveControllerParameters
    from cosim.analysis.reference.model import HopperOde, Mode
    from plant import PlantParameters

    ode = HopperOde(PlantParameters(motor_locked=False), PredictiveControllerParameters())
    state = np.array([0.2275, 0.0, 0.0, 0.0, 0.0])
    sampled = SampledController(PredictiveControllerParameters(), 1e-3)
    calls = []
    evaluate = sampled.law.evaluate
    sampled.law.evaluate = lambda t, *measured: calls.append(t) or evaluate(t, *measured)
    for t in (0.0, 0.0005, 1e-3, 1e-3, 1.5e-3, 2e-3 + 1e-15, 4e-3):
        sampled.sample_if_due(t, ode, False, 0.0, 0.0, state)
    # 0, 1 ms and 2 ms (within 1e-12 s); the repeated 1 ms and the early 4 ms are not samples.
    assert calls == pytest.approx([0.0, 1e-3, 2e-3])
    mode = sampled.hold(Mode(False, 0, 0, 0.0, 0.0))
    assert (mode.held, mode.desired, mode.control) == (sampled.torque, sampled.desired, sampled.control)
    assert isinstance(SampledController(AdaptiveControllerParameters(), 1e-3).law, AdaptiveForceController)


# -- verdicts ----------------------------------------------------------------------------------

def test_a_verdict_reads_as_a_success_only_when_it_is_one():
    assert verdict("1", True) == "reproduced" and verdict("6", False) == "not reproduced"
    # 7a and 7b are shortcomings of the thesis law: holding means the flaw shows.
    assert verdict("7a", True) == "shown" and verdict("7b", False) == "not shown"


def test_the_gain_dependent_claims_judge_each_run_by_its_own_criterion():
    def metrics(**values):
        defaults = dict(rms_force_error=1.0, last_apex_phase_shift_ms=0.0, max_body_error_mm=1.0, spring_work_share=0.9,
                        hops=[], peak_force_overshoot=0.0)
        return SimpleNamespace(**{**defaults, **values})

    good = metrics()
    passive = metrics(rms_force_error=10.0, last_apex_phase_shift_ms=100.0, max_body_error_mm=50.0)
    claims = gain_dependent_claims(good, good, (0.0, 1.0, 0.5), passive, passive, nominal_peak=600.0, apex_height=0.2275)
    assert set(claims) == {"3", "5", "6", "7a", "7b"}
    assert claims["3"] and claims["5"] and claims["6"]
    weak_soft = metrics(spring_work_share=0.4)  # the soft run's share alone decides claim 6 here
    assert not gain_dependent_claims(good, weak_soft, (0.0, 1.0, 0.5), passive, passive, 600.0, 0.2275)["6"]
    bad_drop = metrics(max_body_error_mm=60.0)   # deviates more than the passive run: claim 3 only
    both = gain_dependent_claims(bad_drop, good, (0.0, 1.0, 0.5), passive, passive, 600.0, 0.2275)
    assert not both["3"] and both["5"]


# -- the seven claims on six runs made by hand ---------------------------------------------------

def _hop(touchdown=0.126, liftoff=0.214, peak=600.0, stance=0.088, overshoot=0.0, apex=0.2275):
    return SimpleNamespace(touchdown_time=touchdown, liftoff_time=liftoff, peak_force=peak, stance_duration=stance,
                           force_overshoot=overshoot, apex_height=apex)


def _metrics(hops, **values):
    defaults = dict(motor_positive_work=0.0, motor_negative_work=0.0, last_apex_phase_shift_ms=0.0, rms_force_error=1.0,
                    max_body_error_mm=1.0, spring_work_share=0.9)
    return SimpleNamespace(hops=hops, **{**defaults, **values})


def _runs(controller="force"):
    t = np.linspace(0.0, 1.0, 1001)
    flat = result(t, plant__body_height=0.2 + 0.01 * np.sin(t), plant__motor_angle=np.zeros_like(t))
    # The soft run's motor angle rises to mid-stance of its second hop (0.5 s to 0.6 s) and falls after.
    bump = result(t, plant__body_height=0.2 + 0.01 * np.sin(t), plant__motor_angle=np.interp(t, [0, 0.5, 0.55, 0.6, 1], [0, 0.1, 0.3, 0.2, 0]))
    shifted = result(t, plant__body_height=0.2 + 0.01 * np.sin(t) + 2e-6, plant__motor_angle=np.zeros_like(t))
    return {
        ("undisturbed", "passive"): (flat, _metrics([_hop()])),
        ("undisturbed", controller): (shifted, _metrics([_hop()], motor_positive_work=0.004, motor_negative_work=-0.002,
                                                          spring_work_share=0.97)),
        ("drop", "passive"): (flat, _metrics([_hop(), _hop(peak=700.0)], last_apex_phase_shift_ms=-25.0, rms_force_error=80.0,
                                             max_body_error_mm=40.0)),
        ("drop", controller): (flat, _metrics([_hop(), _hop(overshoot=45.0)], last_apex_phase_shift_ms=3.0, rms_force_error=20.0,
                                              max_body_error_mm=12.0, spring_work_share=0.8)),
        ("soft", "passive"): (flat, _metrics([_hop(), _hop(stance=0.1, peak=500.0)], last_apex_phase_shift_ms=15.0,
                                             rms_force_error=60.0, max_body_error_mm=30.0)),
        ("soft", controller): (bump, _metrics([_hop(), _hop(touchdown=0.5, liftoff=0.6), _hop(apex=0.2250)], rms_force_error=10.0,
                                              max_body_error_mm=8.0, spring_work_share=0.7)),
    }


def test_the_claims_carry_their_criteria_and_the_numbers_they_were_applied_to():
    from cosim.analysis.claims import evaluate_claims

    claims = evaluate_claims(_runs("predictive"), nominal_peak=600.0, hop_amplitude=0.0775, peak_spring_energy=18.0,
                             apex_height=0.2275, controller="predictive")
    assert [c.number for c in claims] == ["1", "2", "3", "4", "5", "6", "7a", "7b"]
    assert [c.holds for c in claims] == [True, True, True, True, True, True, True, True]
    measured = {c.number: c.measured for c in claims}
    criterion = {c.number: c.criterion for c in claims}
    assert measured["1"] == "max |dy| = 0.002 mm, |W+| + |W-| = 0.006 J"
    assert criterion["1"] == ("max |y_force - y_passive| < 1 % of the hop amplitude (0.78 mm) and motor work |W+| + |W-| < 1 % of "
                              "the peak spring energy (0.180 J)")
    assert measured["2"] == "drop-hop peak 700.0 N vs F*_pk 600.0 N; last-apex shift -25.00 ms"
    assert measured["3"] == ("RMS force error 20.0 vs 80.0 N; last-apex shift 3.00 vs -25.00 ms; max CoM error 12.0 vs 40.0 mm")
    assert measured["4"] == "stance 0.1000 vs 0.0880 s; peak 500.0 N; last-apex shift 15.00 ms"
    assert measured["5"] == ("RMS force error 10.0 vs 60.0 N; motor angle at touchdown / mid / liftoff 0.100 / 0.300 / 0.200 rad; "
                             "max CoM error 8.0 vs 30.0 mm")
    assert measured["6"] == "undisturbed 97 %, drop 80 %, soft 70 %; undisturbed motor work 0.006 J"
    assert measured["7a"] == "overshoot 45.0 N (5 % of F*_pk = 30.0 N)"
    assert measured["7b"] == "apex heights after each hop +0.00, +0.00, -2.50 mm from y0"


@pytest.mark.parametrize("change, claim", [
    ({("undisturbed", "force"): dict(motor_positive_work=0.2)}, {"1", "6"}),    # the motor works: claims 1 and 6 fall
    ({("drop", "passive"): dict(last_apex_phase_shift_ms=5.0)}, {"2", "3"}),    # no passive phase shift, nor one to beat by 4x
    ({("soft", "passive"): dict(last_apex_phase_shift_ms=2.0)}, {"4"}),
    ({("soft", "force"): dict(max_body_error_mm=31.0)}, {"5"}),
    ({("drop", "force"): dict(spring_work_share=0.4)}, {"6"}),
    ({("drop", "passive"): dict(hops=[_hop(), _hop(peak=620.0)])}, {"2"}),           # under 1.05 F*_pk
    ({("soft", "passive"): dict(hops=[_hop(), _hop(stance=0.092, peak=500.0)])}, {"4"}),  # under 1.05 x the first stance
    ({("soft", "passive"): dict(hops=[_hop(), _hop(stance=0.1, peak=580.0)])}, {"4"}),   # above 0.95 F*_pk
])
def test_each_claim_falls_on_its_own_numbers(change, claim):
    from cosim.analysis.claims import evaluate_claims

    runs = _runs()
    for key, values in change.items():
        record, metrics = runs[key]
        runs[key] = (record, SimpleNamespace(**{**vars(metrics), **values}))
    claims = evaluate_claims(runs, 600.0, 0.0775, 18.0, 0.2275)
    assert {c.number for c in claims if not c.holds} == claim


def test_claims_7a_and_7b_are_not_shown_without_an_overshoot_or_a_lost_apex():
    from cosim.analysis.claims import evaluate_claims

    runs = _runs()
    record, drop = runs["drop", "force"]
    runs["drop", "force"] = (record, SimpleNamespace(**{**vars(drop), "hops": [_hop(), _hop(overshoot=29.0)]}))
    record, soft = runs["soft", "force"]
    runs["soft", "force"] = (record, SimpleNamespace(**{**vars(soft), "hops": [_hop(), _hop(touchdown=0.5, liftoff=0.6),
                                                                                _hop(apex=0.2266), _hop(apex=math.nan)]}))
    claims = {c.number: c for c in evaluate_claims(runs, 600.0, 0.0775, 18.0, 0.2275)}
    assert not claims["7a"].holds and not claims["7b"].holds
    assert claims["7b"].measured == "apex heights after each hop +0.00, +0.00, -0.90 mm from y0"


# -- a run's metrics on a result made by hand ---------------------------------------------------

def _made_run(nominal, stamps=True):
    """Two hops of the nominal hopper, its body 3 mm high, its toe force 2 N over the profile,
    a motor whose work rises 0.5 J then falls 0.1 J and whose torque is at or over the limit for 0.15 s."""
    from cosim.result import ResultEvent

    t = np.linspace(0.0, 0.8, 8001)
    desired = nominal.desired_force_array(t)
    contact = desired > 0.0
    power = np.where(t < 0.5, 1.0, -1.0 / 3.0)          # +0.5 J in 0.5 s, then -0.1 J in 0.3 s
    work = np.concatenate(([0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))))
    # 30 N.m for 0.1 s, then exactly the 25 N.m limit (saturated too) for 0.05 s.
    torque = np.where((t >= 0.2) & (t < 0.3), 30.0, np.where((t >= 0.3) & (t < 0.35), 25.0, 5.0))
    spring_power = np.where(t < 0.1, -4.0, 2.0)          # gives back 4 W for 0.1 s: 0.4 J
    columns = dict(plant__body_height=nominal.body_height_array(t) + 0.003, plant__spring_force=desired + 2.0,
                   plant__in_contact=contact.astype(float), plant__motor_power=power, plant__motor_work=work,
                   plant__applied_motor_torque=torque, plant__spring_power=spring_power,
                   plant__spring_deflection=(desired + 2.0) / 1e4, plant__body_velocity=np.gradient(nominal.body_height_array(t), t))
    events = []
    if stamps:
        for hop in (1, 2):
            down = nominal.touchdown_time(hop) + 1e-3 * hop         # 1 and 2 ms late
            events += [ResultEvent("touchdown", down), ResultEvent("liftoff", down + nominal.stance_duration),
                       ResultEvent("apex", nominal.apex_time(hop) + 5e-3 * hop)]
    return result(t, **columns), events


def test_a_runs_metrics_on_a_result_with_known_answers():
    from controller import NominalHopper
    from cosim.analysis.metrics import OVERSHOOT_WINDOW, compute_metrics

    nominal = NominalHopper()
    record, events = _made_run(nominal)
    record.events = events
    metrics = compute_metrics(record, nominal, motor_torque_limit=25.0)
    assert len(metrics.hops) == 2
    first, second = metrics.hops
    assert first.touchdown_time == pytest.approx(nominal.touchdown_time(1) + 1e-3)
    assert first.stance_duration == pytest.approx(nominal.stance_duration)
    assert (first.touchdown_lag, second.touchdown_lag) == (pytest.approx(1e-3), pytest.approx(2e-3))
    assert (first.apex_lag, second.apex_lag) == (pytest.approx(5e-3), pytest.approx(1e-2))
    assert metrics.last_apex_phase_shift_ms == pytest.approx(10.0)
    assert first.apex_height == pytest.approx(nominal.body_height(first.apex_time) + 0.003, abs=1e-7)  # interpolated
    # 2 N over the profile throughout (the window after touchdown included) and at the crest.
    assert first.force_overshoot == pytest.approx(2.0) and OVERSHOOT_WINDOW == 0.020
    assert first.peak_force == pytest.approx(nominal.peak_force + 2.0, rel=1e-6)
    assert metrics.max_body_error_mm == pytest.approx(3.0) and metrics.rms_body_error_mm == pytest.approx(3.0)
    assert metrics.rms_force_error == pytest.approx(2.0)
    assert metrics.motor_positive_work == pytest.approx(0.5, rel=1e-3) and metrics.motor_negative_work == pytest.approx(-0.1, rel=1e-2)
    assert metrics.peak_motor_torque == 30.0 and metrics.time_in_saturation == pytest.approx(0.15, abs=2e-4)
    assert metrics.peak_spring_energy == pytest.approx(0.5 * (nominal.peak_force + 2.0) ** 2 / 1e4, rel=1e-6)
    assert metrics.spring_work == pytest.approx(0.4, abs=1e-3)
    assert metrics.spring_work_share == pytest.approx(0.4 / 0.9, rel=1e-2)


def test_a_locked_motor_has_no_peak_torque_and_no_saturation_and_no_limit_means_none():
    from controller import NominalHopper
    from cosim.analysis.metrics import compute_metrics

    nominal = NominalHopper()
    record, events = _made_run(nominal)
    record.events = events
    locked = SimulationResult(record.time, {**record.columns, "plant.motor_power": np.zeros_like(record.time)}, events)
    metrics = compute_metrics(locked, nominal, motor_torque_limit=25.0)
    assert metrics.peak_motor_torque == 0.0 and metrics.time_in_saturation == 0.0
    assert compute_metrics(record, nominal).time_in_saturation == 0.0


def test_the_criteria_the_report_prints_state_the_bounds_the_claims_apply():
    # The bounds below are the ones test_each_claim_falls_on_its_own_numbers crosses.
    from cosim.analysis.claims import evaluate_claims

    criteria = {c.number: c.criterion for c in evaluate_claims(_runs(), 600.0, 0.0775, 18.0, 0.2275)}
    assert criteria == {
        "1": "max |y_force - y_passive| < 1 % of the hop amplitude (0.78 mm) and motor work |W+| + |W-| < 1 % of the peak "
             "spring energy (0.180 J)",
        "2": "peak force of the drop hop > 1.05 F*_pk and |phase shift of the last apex| > 10 ms",
        "3": "RMS |F - F_d| < 50 % of the passive run's, |last-apex shift| < 25 % of the passive run's, max |y - y*| below "
             "the passive run's",
        "4": "soft-hop stance > 1.05 x the first (rigid) stance, peak < 0.95 F*_pk, |last-apex shift| > 10 ms",
        "5": "RMS |F - F_d| < 50 % of the passive run's; in the first soft stance the motor angle rises to mid-stance and "
             "falls after; max |y - y*| below the passive run's",
        "6": "spring share of the positive mechanical work >= 50 % in every force-controlled run, and claim 1's motor-work "
             "test undisturbed",
        "7a": "drop, force-controlled: F - F_d within 20 ms of the delayed touchdown exceeds 5 % of F*_pk",
        "7b": "soft, force-controlled: an apex more than 1 mm below y0",
    }


# -- edges: a sampled law's held torque, a run that ends in stance, a soft run without its hop ----

def test_the_reference_applies_a_sampled_laws_held_torque_within_the_motors_limit():
    from controller import PredictiveControllerParameters
    from cosim.analysis.reference.model import HopperOde, Mode
    from plant import PlantParameters

    state = np.zeros(5)
    sampled = HopperOde(PlantParameters(motor_locked=False, motor_torque_limit=25.0), PredictiveControllerParameters())
    applied = [sampled.applied_torque(Mode(True, 1, 0, 0.0, 0.0, held=held), 0.0, state) for held in (30.0, -30.0, 7.5)]
    assert applied == [25.0, -25.0, 7.5]
    passive = HopperOde(PlantParameters(motor_locked=True), None)
    assert passive.applied_torque(Mode(True, 1, 0, 0.0, 0.0, held=7.5), 0.0, state) == 0.0


def test_a_sampled_controller_reads_the_spring_through_the_contact_it_is_given():
    from controller import PredictiveControllerParameters
    from cosim.analysis.reference.model import HopperOde, Mode
    from plant import PlantParameters

    ode = HopperOde(PlantParameters(motor_locked=False), PredictiveControllerParameters())
    state = np.array([0.14, -0.5, 0.2, 1.0, 0.0])  # the leg (0.15 m at rest) compressed
    sampled = SampledController(PredictiveControllerParameters(), 1e-3)
    seen = []
    evaluate = sampled.law.evaluate
    sampled.law.evaluate = lambda t, *measured: seen.append(measured) or evaluate(t, *measured)
    sampled.sample_if_due(0.0, ode, True, 0.0, 1e-5, state)
    expected = ode.measurements(Mode(True, 0, 0, 0.0, 1e-5), state)
    assert seen == [(*expected, 0.2, 1.0)] and expected[0] > 0.0


def test_a_run_that_ends_in_stance_and_a_run_too_short_for_errors():
    from controller import NominalHopper
    from cosim.analysis.metrics import compute_metrics
    from cosim.result import ResultEvent

    nominal = NominalHopper()
    record, events = _made_run(nominal)
    record.events = [e for e in events if not (e.kind in ("liftoff", "apex") and e.time > 0.5)]  # stops in the second stance
    metrics = compute_metrics(record, nominal)
    last = metrics.hops[-1]
    assert math.isnan(last.liftoff_time) and math.isnan(last.apex_time) and math.isnan(last.stance_duration)
    in_stance = record.time >= last.touchdown_time
    assert last.peak_force == pytest.approx(float(record["plant.spring_force"][in_stance].max()))
    assert metrics.last_apex_phase_shift_ms == pytest.approx(5.0)  # the last apex that happened, the first hop's
    one = SimulationResult(record.time[:1], {k: v[:1] for k, v in record.columns.items()}, [ResultEvent("touchdown", 0.0)])
    short = compute_metrics(one, nominal)
    assert math.isnan(short.max_body_error_mm) and math.isnan(short.rms_force_error)
    assert math.isnan(short.spring_work_share)  # neither spring nor motor did any work


def test_claim_5_is_not_reproduced_without_a_soft_stance_to_judge():
    from cosim.analysis.claims import evaluate_claims, soft_stance_motor_angles

    runs = _runs()
    record, soft = runs["soft", "force"]
    for hops in ([_hop()], [_hop(), _hop(touchdown=0.5, liftoff=math.nan)]):
        runs["soft", "force"] = (record, SimpleNamespace(**{**vars(soft), "hops": hops}))
        assert all(math.isnan(angle) for angle in soft_stance_motor_angles(runs["soft", "force"][1], record))
        claims = {c.number: c for c in evaluate_claims(runs, 600.0, 0.0775, 18.0, 0.2275)}
        assert not claims["5"].holds and "nan / nan / nan rad" in claims["5"].measured
