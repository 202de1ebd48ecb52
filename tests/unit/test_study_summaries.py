"""What a robustness study and the targets table say about rows made by hand.

A study's rows come from runs; here they are written out, so that each number of the summary,
the worst runs and why, the targets' misses and the written files can be checked exactly.
"""

import csv
import json
import math

import pytest
from support.executors import RunsHere

from cosim.studies.robustness import format_summary, summarize, write_robustness
from cosim.studies.targets import STUDIES, TargetStudy, _row_verdict, verdicts, write_targets


def row(controller="thesis", scenario="drop", case="sample", index=0, survived=1, deviation=1.0, error="", **extra):
    values = {"controller": controller, "scenario": scenario, "case": case, "index": index, "plant.body_mass": 10.0 + index,
              "survived": survived, "physically_valid": survived, "fallen": 0, "body_below_ground_s": 0.0,
              "actuator_out_of_travel_s": 0.0, "max_com_deviation_mm": deviation, "apex_error_mm": 0.5 * deviation,
              "period_error_ms": 0.1 * deviation, "error": error, "wall_time_s": 0.1}
    values.update(extra)
    return values


def study(rows, **extra):
    return {"rows": rows, "box": {"plant.body_mass": (9.0, 11.0)}, "controllers": ["thesis"], "scenarios": ["drop"],
            "samples": len(rows), "sampling": "lhs", "seed": 0, "corners": False, "step_size": 1e-3, "coupling": "gauss-seidel",
            "terrain_seeds": None, **extra}


def test_a_summary_counts_percentiles_and_ranks_the_worst_runs():
    rows = [row(index=0, deviation=1.0), row(index=1, deviation=4.0),
            row(index=2, survived=0, deviation=2.0, fallen=1),
            row(index=3, survived=0, deviation=3.0, body_below_ground_s=0.02, fallen=1),
            row(index=4, survived=0, deviation=math.nan, error="plant: doStep failed")]
    (summary,) = summarize(study(rows), worst=4)
    assert (summary["runs"], summary["survived"], summary["failed"], summary["survival_rate"]) == (5, 2, 1, 0.4)
    assert summary["deviation_p50_mm"] == 2.5 and summary["deviation_max_mm"] == 4.0
    assert summary["deviation_p90_mm"] == pytest.approx(3.7)
    assert (summary["apex_error_max_mm"], summary["period_error_max_ms"]) == (2.0, pytest.approx(0.4))
    # Not surviving first, the unknown deviation of a failed run first among them, then the largest.
    assert [(w["case"], w["why"]) for w in summary["worst"]] == [
        ("sample 4", "failed: plant: doStep failed"), ("sample 3", "body below ground"), ("sample 2", "hopping stopped"),
        ("sample 1", "survived")]
    assert summary["worst"][1]["plant.body_mass"] == 13.0 and summary["worst"][1]["survived"] == 0


def test_an_empty_group_and_a_group_without_deviations_are_nan_not_errors():
    (summary,) = summarize(study([row(deviation=math.nan, survived=0, error="lost")]))
    assert summary["runs"] == 1 and math.isnan(summary["deviation_max_mm"]) and math.isnan(summary["apex_error_max_mm"])
    (empty,) = summarize(study([], scenarios=["soft"]))
    assert empty["runs"] == 0 and math.isnan(empty["survival_rate"]) and empty["worst"] == []


def test_the_summary_lines_and_the_written_files(tmp_path):
    rows = [row(index=0, deviation=1.0), row(index=1, survived=0, deviation=30.0, actuator_out_of_travel_s=0.1)]
    the_study = study(rows)
    summary = summarize(the_study)
    lines = format_summary(the_study, summary)
    assert lines[2] == "| thesis | drop | 2 | 1 | 50.0 % | 15.5 / 27.1 / 30 | 15 | 3 |"
    assert lines[4:] == ["worst runs, thesis, drop:", "  sample 1: plant.body_mass=11: 30 mm, actuator out of travel",
                         "  sample 0: plant.body_mass=10: 1 mm, survived"]
    written = write_robustness(the_study, summary, tmp_path / "out")
    assert [p.name for p in written] == ["robustness.csv", "summary.md", "survival.png", "deviation.png"]
    with open(written[0]) as stream:
        table = list(csv.DictReader(stream))
    assert [r["max_com_deviation_mm"] for r in table] == ["1.0", "30.0"] and table[1]["actuator_out_of_travel_s"] == "0.1"
    text = written[1].read_text()
    assert text.startswith("# Robustness: thesis; drop\n\nBox: plant.body_mass in [9, 11]. Cases: 2 samples (lhs, seed 0). "
                           "Step 0.001 s, gauss-seidel.\n")
    assert "\n".join(lines) in text


def target(number):
    return next(s for s in STUDIES if s.row == number)


def test_a_missed_row_lists_its_first_misses_per_scenario_with_their_values():
    rows = [row(scenario=s, index=i, deviation=d, survived=int(d < 25)) for s in ("drop", "soft") for i, d in enumerate((1, 30, 40, 50))]
    verdict = _row_verdict(target(4), rows)
    assert (verdict["meeting"], verdict["missed_runs"], verdict["met"]) == (2, 6, False)
    assert [(m["scenario"], m["case"], m["max_com_deviation_mm"]) for m in verdict["misses"]] == [
        ("drop", "sample 1", 30), ("drop", "sample 2", 40), ("soft", "sample 1", 30), ("soft", "sample 2", 40)]
    assert verdict["misses"][0]["plant.body_mass"] == 11.0 and verdict["misses"][0]["error"] == ""
    assert verdict["by_scenario"]["soft"] == {"runs": 4, "meeting": 1, "valid": 1, "deviation_max_mm": 50, "apex_max_mm": 25.0}
    seeded = TargetStudy(6, "terrain-samples", ("random",), {"plant.body_mass": (9.0, 11.0)}, terrain_seeds=(0, 1))
    miss = _row_verdict(seeded, [row(scenario="random", survived=0, **{"ground.terrain_seed": 7})])["misses"][0]
    assert miss["ground.terrain_seed"] == 7 and set(miss) >= {"time_in_saturation_s", "period_error_ms"}


def test_row_1_counts_both_signs_of_the_motors_work():
    rows = [row(scenario="undisturbed", deviation=0.05, motor_positive_work_J=0.004, motor_negative_work_J=-0.004),
            row(scenario="drop", deviation=11.0), row(scenario="soft", deviation=1.0)]
    verdict = _row_verdict(target(1), rows)
    assert verdict["undisturbed_work_J"] == pytest.approx(0.008) and verdict["met"]
    rows[0]["motor_negative_work_J"] = -0.007
    assert not _row_verdict(target(1), rows)["met"]
    rows[0]["motor_negative_work_J"], rows[2]["max_com_deviation_mm"] = -0.004, 1.1  # the bound itself is met
    assert _row_verdict(target(1), rows)["met"]
    alone = _row_verdict(target(1), rows[:1])  # no drop or soft run: not met, their numbers unknown
    assert not alone["met"] and math.isnan(alone["drop_mm"]) and math.isnan(alone["soft_mm"])


def test_the_targets_files_hold_the_table_and_where_it_was_measured(tmp_path):
    results = {"controllers": ["thesis"], "step_sizes": [1e-3], "wall_time_s": {"1ms/terrain": 2.5},
               "studies": {"1ms/terrain": [row(scenario="random", index=i, survived=int(i < 96)) for i in range(100)]}}
    entries = verdicts(results)
    assert [(e["row"], e["valid"], e["needed"], e["met"]) for e in entries] == [(5, 96, 95, True)]
    md, js = write_targets(results, entries, tmp_path, {"thesis": "thesis law"}, "hopper-cosim robustness-targets")
    lines = md.read_text().splitlines()
    assert lines[0] == "# Targets on an uncertain robot" and "by `hopper-cosim robustness-targets`" in lines[2]
    assert lines[4] == "| # | case | h | target | thesis law |"
    assert lines[6] == "| 5 | terrain | 1 ms | physically valid on at least 95 of 100 | 96/100 valid (met) |"
    payload = json.loads(js.read_text())
    assert payload["measured"]["command"] == "hopper-cosim robustness-targets"
    import re

    assert re.fullmatch(r"\d{4}-\d\d-\d\d", payload["measured"]["date"]) and js.read_text().startswith('{\n "measured"')
    assert payload["measured"]["wall_time_s"] == {"1ms/terrain": 2.5}
    assert payload["table"] == lines[4:7] and payload["law_names"] == {"thesis": "thesis law"}
    assert payload["entries"][0]["valid"] == 96 and payload["step_sizes"] == [1e-3]


def test_a_step_size_study_compares_each_run_with_the_reference_and_writes_every_column(tmp_path):
    """The passive hopper undisturbed, its runs made from the study's own reference: the same
    trajectory at 1 ms (errors 0), the body 0.5 % of the hop amplitude higher at 2 ms (still the
    passive hopper), 2 % higher at 3 ms (not), and a failed run at 4 ms."""
    from cosim.analysis.cases import reference_case
    from cosim.analysis.reference import simulate_reference
    from cosim.studies.sensitivity import sensitivity_study, write_sensitivity
    from cosim.studies.tasks import KEPT_COLUMNS, CosimOutcome

    case = reference_case("undisturbed", "passive", ["plant.body_mass=12"])  # the reference takes the runs' --set values
    reference = simulate_reference(case.plant, case.schedule, None, 3 * case.nominal.period)
    amplitude = case.nominal.initial_body_height - case.nominal.minimum_body_height
    shifts = {1e-3: 0.0, 2e-3: 0.005 * amplitude, 3e-3: 0.02 * amplitude}

    def answer(task):
        if task.step_size not in shifts:
            return CosimOutcome(task, error="plant: doStep failed at t = 0.1 s: status 3")
        trajectory = {"time": reference.time, **{n: reference[n] for n in KEPT_COLUMNS if n in reference.columns}}
        trajectory["plant.body_height"] = trajectory["plant.body_height"] + shifts[task.step_size]
        return CosimOutcome(task, wall_time=0.25, trajectory=trajectory)

    executor = RunsHere(answer)
    study = sensitivity_study("undisturbed", "passive", [4e-3, 1e-3, 3e-3, 2e-3, 1e-3], executor, "jacobi", ("plant.body_mass=12",))
    assert [(t.step_size, t.coupling, t.assignments, t.keep_trajectory) for t in executor.tasks] == [
        (h, "jacobi", ("plant.body_mass=12",), True) for h in (1e-3, 2e-3, 3e-3, 4e-3)]
    rows = study["rows"]
    assert [r["step_size"] for r in rows] == [1e-3, 2e-3, 3e-3, 4e-3]
    assert rows[0]["max_body_error_mm"] == 0.0 and rows[0]["rms_body_error_mm"] == 0.0
    assert rows[1]["max_body_error_mm"] == pytest.approx(5 * amplitude) and rows[2]["max_body_error_mm"] == pytest.approx(20 * amplitude)
    assert [r["disturbance_rejected"] for r in rows[:3]] == [True, True, False]
    assert all(r["hop_count_difference"] == 0 and r["peak_force_error_N"] == 0.0 and r["wall_time_s"] == 0.25 for r in rows[:3])
    assert rows[3] == {"step_size": 4e-3, "error": "plant: doStep failed at t = 0.1 s: status 3"}
    assert study["largest_rejecting_step"] == 2e-3 and study["coupling"] == "jacobi"
    assert study["criterion"] == "claim 1: within 1 % of the hop amplitude of the passive hopper"
    assert study["sampled_reference"] is False
    csv_path, png = write_sensitivity(study, tmp_path)
    with open(csv_path) as stream:
        table = list(csv.DictReader(stream))
    assert [float(r["step_size"]) for r in table] == [1e-3, 2e-3, 3e-3, 4e-3]
    assert [r["disturbance_rejected"] for r in table[:3]] == ["1", "1", "0"] and table[3]["max_body_error_mm"] == "nan"
    assert float(table[1]["rms_body_error_mm"]) == pytest.approx(5 * amplitude) and png.stat().st_size > 0


def test_a_journal_keeps_each_result_whole_resumes_only_its_own_sweep_and_says_what_differs(tmp_path):
    from cosim.errors import SystemDescriptionError
    from cosim.studies.journal import Journal

    journal = Journal(tmp_path, {"scenario": "random", "seeds": "0..3", "set": []})
    assert not Journal.exists_in(tmp_path) and journal.finished_runs() == 0
    with pytest.raises(SystemDescriptionError, match=f"--resume: no journal of an interrupted sweep in {tmp_path}"):
        journal.start(resume=True)
    journal.start(resume=False)
    assert Journal.exists_in(tmp_path)
    journal.record(0, "task 0", {"value": 1.5})
    journal.record(2, "task 2", {"value": 2.5})
    assert journal.finished_runs() == 2
    assert journal.load(["task 0", "task 1", "other task"]) == {0: {"value": 1.5}}  # a file of another task is ignored
    journal.start(resume=True)  # the same arguments: resumed, nothing removed
    assert journal.finished_runs() == 2
    other = Journal(tmp_path, {"scenario": "random", "seeds": "0..4", "set": None})
    assert other.differences() == ['seeds: journal "0..3", now "0..4"', "set: journal [], now (none)"]
    with pytest.raises(SystemDescriptionError) as refused:
        other.start(resume=True)
    assert refused.value.problems == [f"--resume: the journal in {other.folder} is of a sweep with other arguments:",
                                      '  seeds: journal "0..3", now "0..4"', "  set: journal [], now (none)",
                                      "give the same arguments, or drop --resume (with --force) to start over"]
    other.start(resume=False)  # a fresh journal: the old runs are gone
    assert other.finished_runs() == 0 and other.differences() == []
    other.remove()
    assert not Journal.exists_in(tmp_path)


def test_a_passive_hopper_dropped_from_1_mm_higher_is_judged_1_mm_off_its_apex_every_hop():
    """Energy is conserved: every apex is 1 mm above the nominal y0, the period is the higher
    hop's (its own nominal), and nothing fails."""
    from cosim.analysis.cases import reference_case
    from cosim.analysis.reference import simulate_reference
    from cosim.hopper.model import nominal_from_start_values
    from cosim.studies.robustness import judge

    nominal = reference_case("undisturbed", "passive", []).nominal
    higher = reference_case("undisturbed", "passive", [f"plant.initial_body_height={nominal.initial_body_height + 1e-3!r}"])
    result = simulate_reference(higher.plant, higher.schedule, None, 8 * nominal.period)
    verdict = judge(result, nominal, 25.0)
    assert (verdict["survived"], verdict["physically_valid"], verdict["fallen"]) == (1, 1, 0)
    assert verdict["apex_error_mm"] == pytest.approx(1.0, abs=1e-6)
    own_period = nominal_from_start_values({"initial_body_height": nominal.initial_body_height + 1e-3}).period
    assert verdict["mean_period_ms"] == pytest.approx(1e3 * own_period, abs=1e-6)
    assert verdict["period_error_ms"] == pytest.approx(1e3 * abs(own_period - nominal.period), abs=1e-6)
    assert verdict["hops"] >= 7 and verdict["motor_positive_work_J"] == 0.0 and verdict["time_in_saturation_s"] == 0.0
    assert verdict["max_com_deviation_mm"] > 1.0  # the higher hop drifts out of phase with the nominal one


def test_a_robustness_study_runs_every_case_and_keeps_a_failed_run_as_a_row():
    from cosim.studies.robustness import robustness_study
    from cosim.studies.tasks import CosimOutcome

    def answer(task):
        kind, index, values = task.label
        if index == 1:
            return CosimOutcome(task, error="plant: doStep failed at t = 0.2 s: status 3")
        return CosimOutcome(task, {"survived": 1, "max_com_deviation_mm": 2.0 + index}, 0.5)

    executor = RunsHere(answer)
    study = robustness_study(["thesis"], ["drop"], {"plant.body_mass": (9.0, 11.0)}, executor, samples=1, stop_time=0.5,
                             assignments=("sensors.encoder_counts=4096",), sensors=True)
    assert [(t.scenario, t.controller, t.stop_time, t.sensors, t.assignments) for t in executor.tasks] == [
        ("drop", "thesis", 0.5, True, ("sensors.encoder_counts=4096", f"plant.body_mass={mass!r}"))
        for mass in (9.0, 11.0, study["rows"][2]["plant.body_mass"])]
    assert [(r["case"], r["index"], r["survived"], r["error"]) for r in study["rows"]] == [
        ("corner", 0, 1, ""), ("corner", 1, 0, "plant: doStep failed at t = 0.2 s: status 3"), ("sample", 0, 1, "")]
    assert study["rows"][0] == {"controller": "thesis", "scenario": "drop", "case": "corner", "index": 0, "plant.body_mass": 9.0,
                                "survived": 1, "max_com_deviation_mm": 2.0, "wall_time_s": 0.5, "error": ""}
    assert 9.0 <= study["rows"][2]["plant.body_mass"] <= 11.0 and summarize(study)[0]["failed"] == 1


def test_the_targets_run_each_study_per_step_with_its_sensors_and_keep_its_rows(tmp_path):
    from cosim.studies.targets import run_targets
    from cosim.studies.tasks import CosimOutcome

    studies = (TargetStudy(2, "corners", ("undisturbed",), {"sensors.spring_deflection_offset": (-1e-4, 1e-4)}, stop_time=0.5),
               TargetStudy(1, "nominal", ("undisturbed", "drop"), {"plant.body_mass": (10.0, 10.0)}, corners=False, samples=1,
                           stop_time=0.5, per_step=False))
    executor = RunsHere(lambda task: CosimOutcome(task, {"survived": 1, "physically_valid": 1, "max_com_deviation_mm": 1.0}, 0.1))
    said = []
    results = run_targets(["thesis"], [1e-3, 4e-3], executor, tmp_path, studies, progress=said.append)
    assert sorted(results["studies"]) == ["1ms/corners", "1ms/nominal", "4ms/corners"]
    assert [len(rows) for rows in results["studies"].values()] == [2, 2, 2]
    assert said[:3] == ["row 2 (corners), undisturbed, h = 1 ms", "row 1 (nominal), undisturbed, h = 1 ms", "row 1 (nominal), drop, h = 1 ms"]
    assert [t.sensors for t in executor.tasks[:2]] == [True, True] and not executor.tasks[2].sensors
    assert {t.step_size for t in executor.tasks} == {1e-3, 4e-3}
    assert (tmp_path / "4ms" / "corners" / "robustness.csv").exists() and not (tmp_path / "4ms" / "nominal").exists()
    nominal = (tmp_path / "1ms" / "nominal" / "summary.md").read_text()  # a study of two scenarios: both in one summary
    assert "| thesis | undisturbed | 1 | 1 | 100.0 % |" in nominal and "| thesis | drop | 1 | 1 | 100.0 % |" in nominal
