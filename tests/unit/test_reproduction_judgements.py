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
    bounds = {name: t.bound for name, t in targets.items()}
    assert [bounds[f"undisturbed: {n}"] for n in ("max |y - y_passive| [mm]", "|W+| + |W-| of the motor [J]")] == ["<= 0.1 mm", "<= 0.01 J"]
    assert [b for n, b in bounds.items() if n.startswith("soft")] == ["<= 10 mm", "<= 2 mm", "<= 2 ms", "<= 1.1", "<= 1"]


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


# --- report.md's sections, on hand-made data -----------------------------------------------------

def sweep_point(force_hz, retract_hz, inertia=1.0, drop=(12.0, 0.5, 0.004), soft=(1.5, 0.25, 0.002), claims=None):
    from cosim.studies.gains import SweepPoint

    def run(error, work, saturation):
        return SimpleNamespace(max_body_error_mm=error, motor_positive_work=work, time_in_saturation=saturation)

    return SweepPoint(force_hz, retract_hz, inertia, run(drop[0], 1.0, drop[2]), run(soft[0], 2.0, soft[2]), drop[1], soft[1],
                      claims or {"3": True, "5": False})


def test_the_predictive_sweep_section_marks_the_best_point_and_says_whether_the_defaults_are_it():
    from cosim.reproduction.report import _predictive_sweep_section

    best, other = sweep_point(30, 4), sweep_point(20, 2, drop=(20.0, 0.9, 0.0), claims={"3": False, "5": False})
    inertia = sweep_point(30, 4, inertia=2.0)
    data = {"settings": {"predictive": {"force_bandwidth": 30.0, "com_bandwidth": 4.0}}}
    lines = _predictive_sweep_section(data, ([other, best], best, [inertia]))
    assert lines[1] == "## The predictive law: its sweep"
    table = lines[lines.index("| force loop [Hz] | CoM loop [Hz] | drop max CoM error [mm] (x passive) | soft max CoM error [mm] "
                              "(x passive) | score | motor work + [J] | claims that hold (of 3, 5, 6, 7a, 7b) |"):]
    assert table[2:4] == ["| 20 | 2 | 20.0 (0.90) | 1.5 (0.25) | 0.900 | 3.0 | none |",
                          "| 30 | 4 | 12.0 (0.50) | 1.5 (0.25) | 0.500 **best** | 3.0 | 3 |"]
    assert "Best: 30 Hz force loop, 4 Hz CoM loop. The defaults are this point." in lines
    assert lines[-1] == "| 2 | 12.0 mm (0.50) | 1.5 mm (0.25) | 4.0 / 2.0 | 3 |"
    assert lines[-3].startswith("| I [kg.m2] | drop max CoM error (x passive) |")
    moved = {"settings": {"predictive": {"force_bandwidth": 30.0, "com_bandwidth": 3.0}}}
    said = [line for line in _predictive_sweep_section(moved, ([best], best, [])) if line.startswith("Best:")]
    assert said == ["Best: 30 Hz force loop, 4 Hz CoM loop. **The defaults (30 / 3 Hz) are not the sweep's best.**"]


def test_the_targets_section_gives_each_verdict_and_the_drops_limits_when_a_drop_target_is_missed():
    from cosim.reproduction.report import _number, _targets_section
    from cosim.reproduction.targets import Target

    meta = {"step_size": 1e-3, "target_step": 4e-3,
            "physical_limits": {"leg_acceleration": 86.0, "leg_mass": 2.5, "fastest_search_ms": 28.04, "search_delay_ms": 31.2,
                                "force_cap": 330.0, "time_at_cap_ms": 41.0}}
    targets = [Target("undisturbed: max |y - y_passive| [mm]", "<= 0.1 mm", 0.0017, 0.002, 7.4, True, True),
               Target("drop: max CoM deviation from the nominal [mm]", "<= 10 mm", 11.6, float("nan"), 17.9, False, False)]
    lines = _targets_section(meta, targets)
    assert lines[5] == "| target | bound | predictive, 1 ms | met | predictive, 4 ms | thesis law, 1 ms | 4 ms beats thesis at 1 ms |"
    assert lines[7:9] == ["| undisturbed: max \\|y - y_passive\\| [mm] | <= 0.1 mm | 0.0017 | yes | 0.002 | 7.4 | yes |",
                          "| drop: max CoM deviation from the nominal [mm] | <= 10 mm | 11.6 | **no** | n/a | 17.9 | **no** |"]
    assert lines[10] == "Met at 1 ms: 1 of 2; at 4 ms as good as the thesis law at 1 ms: 1 of 2."
    assert "86 m/s2" in lines[12] and "2.5 kg at the toe" in lines[12] and "28.0 ms" in lines[12] and "31.2 ms late" in lines[12]
    assert "330 N" in lines[12] and "41 ms of the stance" in lines[12]
    met = _targets_section(meta, targets[:1])
    assert len(met) == 10 and met[-1] == "Met at 1 ms: 1 of 1; at 4 ms as good as the thesis law at 1 ms: 1 of 1."
    assert [_number(v) for v in (None, float("inf"), 0.012345, 12345.0)] == ["n/a", "n/a", "0.0123", "1.23e+04"]


def test_a_sweep_point_in_metrics_json_keeps_every_number_under_its_name():
    from cosim.reproduction.study import _point_dict

    point = sweep_point(30, 4)
    point.drop.rms_force_error, point.soft.rms_force_error = 3.5, 1.25
    point.drop.last_apex_phase_shift_ms, point.soft.last_apex_phase_shift_ms = -1.5, 0.5
    assert _point_dict(point) == {
        "force_hz": 30, "retract_hz": 4, "reflected_inertia": 1.0, "drop_max_body_error_mm": 12.0, "soft_max_body_error_mm": 1.5,
        "drop_ratio": 0.5, "soft_ratio": 0.25, "score": 0.5, "motor_positive_work": 3.0, "drop_rms_force_error": 3.5,
        "soft_rms_force_error": 1.25, "drop_last_apex_shift_ms": -1.5, "soft_last_apex_shift_ms": 0.5,
        "claims": {"3": True, "5": False}}


LIVE = {"adaptive": {"undisturbed_mm": 0.0512, "undisturbed_work_J": 0.0081, "drop_mm": 9.123, "soft_mm": float("nan")}}
LAWS = {"adaptive": "adaptive law"}
LIVE_TABLE = ["", "Row 1 measured by this reproduction (Gauss-Seidel, three nominal periods, CoM deviation from the nominal hopper):",
              "", "| law | undisturbed [mm] | undisturbed motor work [J] | drop [mm] | soft [mm] |", "|---|---|---|---|---|",
              "| adaptive law | 0.0512 | 0.0081 | 9.123 | n/a |"]


def test_without_a_targets_table_the_section_says_how_to_make_one_and_shows_row_1():
    from cosim.reproduction.robustness_targets import targets_section

    assert targets_section(None, "nowhere", LIVE, LAWS) == [
        "", "## The laws on an uncertain robot: the robustness targets", "",
        "No targets.json given and none shipped: run `hopper-cosim robustness-targets --out-dir DIR` and "
        "`hopper-cosim reproduce --targets DIR/targets.json`.", *LIVE_TABLE]


def test_a_targets_table_is_shown_with_what_missed_it():
    from cosim.reproduction.robustness_targets import targets_section

    targets = {"measured": {"date": "2026-12-17", "machine": "2 cores", "command": "hopper-cosim robustness-targets"},
               "table": ["| # | case |", "|---|---|"],
               "entries": [{"row": 1, "name": "nominal", "controller": "adaptive", "met": False, "undisturbed_mm": 0.2,
                            "undisturbed_work_J": 0.01, "drop_mm": 12.0, "soft_mm": float("inf"), "runs": 3},
                           {"row": 5, "name": "terrain", "controller": "adaptive", "met": True, "runs": 100}]}
    lines = targets_section(targets, "targets.json", LIVE, LAWS)
    assert lines[3].startswith("From targets.json, measured 2026-12-17 (2 cores) by `hopper-cosim robustness-targets`; ")
    assert lines[4:7] == ["", "| # | case |", "|---|---|"]
    assert "- row 1, adaptive law: undisturbed 0.2 mm / 0.01 J, drop 12 mm, soft n/a mm" in lines
    assert lines[-len(LIVE_TABLE):] == LIVE_TABLE


def test_the_full_sweep_adds_the_thesis_laws_force_bandwidths_at_each_other_inertia():
    from cosim.reproduction.study import FORCE_BANDWIDTHS, INERTIAS, _sweep_plans
    from cosim.studies.gains import SWEEP_OPTIONS

    plans = _sweep_plans(True, True, "force", None, 12.0, 10.0, None, None)
    others = [inertia for inertia in INERTIAS if inertia != 1.0]
    assert sorted(k for k in plans if isinstance(k, tuple)) == [("best", inertia) for inertia in sorted(others)]
    for inertia in others:
        settings, controller, options = plans["best", inertia]
        assert settings == [(f, 10.0, inertia) for f in FORCE_BANDWIDTHS] and (controller, options) == ("force", SWEEP_OPTIONS)
    assert not any(isinstance(k, tuple) for k in _sweep_plans(True, False, "force", None, 12.0, 10.0, None, None))


def test_the_reports_list_of_misses_numbers_the_second_steps_rows_as_the_table_does():
    # The table calls rows 2 to 6 at the second step "7"; the list of misses below it must too.
    from cosim.reproduction.robustness_targets import load_targets, targets_section

    targets = load_targets(None)
    second = f"h = {1e3 * targets['step_sizes'][1]:g} ms"
    listed = [line for line in targets_section(targets, "shipped", {}, {}) if line.startswith("- row") and second in line]
    assert listed and all(line.startswith("- row 7 (") and "row's study" not in line for line in listed), listed
    assert "- row 7 (corners, row 2's study, h = 4 ms)" in "\n".join(listed)
