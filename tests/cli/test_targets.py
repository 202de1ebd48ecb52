"""The robustness targets: each row's verdict on constructed runs on both sides of its bound,
and the command's table, files and refusals."""

from __future__ import annotations

import json
import math

import pytest

from cosim.cli import main
from cosim.studies.targets import STUDIES, format_targets, verdicts


def _run(controller="adaptive", scenario="undisturbed", **numbers) -> dict:
    row = {"controller": controller, "scenario": scenario, "case": "corner", "index": 0, "physically_valid": 1,
           "max_com_deviation_mm": 1.0, "apex_error_mm": 0.5, "period_error_ms": 0.5, "motor_positive_work_J": 0.001,
           "motor_negative_work_J": -0.001, "time_in_saturation_s": 0.0, "error": ""}
    row.update(numbers)
    return row


def _verdict(row: int, runs: list[dict], step: float = 1e-3) -> dict:
    study = STUDIES[row - 1]
    results = {"controllers": ["adaptive"], "step_sizes": [step], "studies": {f"{1e3 * step:g}ms/{study.name}": runs}}
    (entry,) = verdicts(results, [study])
    return entry


@pytest.mark.parametrize("numbers, met", [
    ({}, True),
    ({"apex_error_mm": 2.01}, False), ({"apex_error_mm": 1.99}, True),
    ({"period_error_ms": 1.01}, False), ({"period_error_ms": 0.99}, True),
    ({"physically_valid": 0}, False),
    ({"apex_error_mm": math.nan}, False),  # no steady hops: not a met target
])
def test_rows_2_and_3_need_every_run_valid_within_2_mm_and_1_ms(numbers, met):
    for row in (2, 3):
        entry = _verdict(row, [_run(), _run(**numbers)])
        assert entry["met"] is met, (row, numbers)
        assert entry["meeting"] == (2 if met else 1)
        assert len(entry["misses"]) == (0 if met else 1)


@pytest.mark.parametrize("numbers, met", [
    ({}, True), ({"max_com_deviation_mm": 25.1}, False), ({"max_com_deviation_mm": 24.9}, True),
    ({"apex_error_mm": 2.1}, False), ({"physically_valid": 0}, False),
])
def test_row_4_needs_25_mm_and_the_apex_back_per_scenario(numbers, met):
    runs = [_run(scenario="drop"), _run(scenario="soft", **numbers)]
    entry = _verdict(4, runs)
    assert entry["met"] is met
    assert entry["by_scenario"]["drop"]["meeting"] == 1
    assert entry["by_scenario"]["soft"]["meeting"] == (1 if met else 0)


@pytest.mark.parametrize("row, valid, met", [(5, 95, True), (5, 94, False), (6, 90, True), (6, 89, False)])
def test_rows_5_and_6_count_the_valid_runs(row, valid, met):
    runs = [_run(scenario="random", physically_valid=int(i < valid)) for i in range(100)]
    entry = _verdict(row, runs)
    assert (entry["valid"], entry["met"], entry["missed_runs"]) == (valid, met, 100 - valid)


@pytest.mark.parametrize("numbers, met", [
    ({}, True), ({"undisturbed": {"max_com_deviation_mm": 0.11}}, False), ({"undisturbed": {"motor_positive_work_J": 0.02}}, False),
    ({"drop": {"max_com_deviation_mm": 11.7}}, False), ({"soft": {"max_com_deviation_mm": 1.2}}, False),
    ({"drop": {"max_com_deviation_mm": 11.5}, "soft": {"max_com_deviation_mm": 1.05}}, True),
])
def test_row_1_holds_the_predictive_laws_numbers(numbers, met):
    runs = [_run(scenario=s, **{"max_com_deviation_mm": 0.01, **numbers.get(s, {})}) for s in ("undisturbed", "drop", "soft")]
    assert _verdict(1, runs)["met"] is met


def test_the_table_has_a_column_per_law_and_row_7_at_the_second_step():
    rows = {f"{h}ms/{s.name}": [_run(controller=c, scenario=sc) for c in ("force", "adaptive") for sc in s.scenarios]
            for h in (1, 4) for s in STUDIES}
    results = {"controllers": ["force", "adaptive"], "step_sizes": [1e-3, 4e-3], "studies": rows}
    lines = format_targets(results, verdicts(results), {"force": "thesis law", "adaptive": "adaptive law"})
    assert lines[0] == "| # | case | h | target | thesis law | adaptive law |"
    numbers = [line.split("|")[1].strip() for line in lines[2:]]
    assert numbers == ["1", "2", "3", "4", "5", "6", "7", "7", "7", "7", "7", "7"]


def test_the_command_writes_the_table_and_its_studies(tmp_path, built_fmus, monkeypatch, capsys):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    out = tmp_path / "targets"
    assert main(["robustness-targets", "--rows", "1", "--out-dir", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| 1 | nominal | 1 ms |" in printed and "adaptive law" in printed and "thesis law" in printed
    saved = json.loads((out / "targets.json").read_text())
    by_law = {e["controller"]: e for e in saved["entries"]}
    assert by_law["adaptive"]["met"] and not by_law["force"]["met"]  # the thesis law drifts 7.4 mm
    assert by_law["adaptive"]["drop_mm"] == pytest.approx(11.56, abs=0.01)
    assert (out / "1ms" / "nominal" / "robustness.csv").exists()
    assert main(["robustness-targets", "--rows", "1", "--out-dir", str(out)]) == 2  # an earlier run is kept
    assert "holds targets.json from an earlier run" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, message", [
    (["--rows", "0,2"], "--rows '0,2': no row 0; rows are 1 to 6"),
    (["--rows", "a"], "--rows 'a': expected a comma list of row numbers"),
    (["--controller", "forse"], "--controller 'forse': unknown"),
])
def test_bad_input_is_refused_before_the_first_run(tmp_path, capsys, arguments, message):
    assert main(["robustness-targets", *arguments, "--out-dir", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_readme_and_the_robustness_page_show_the_shipped_table_and_say_what_it_says():
    """The table the README and docs/robustness.md print is the shipped targets.json's, line for
    line, and the README's sentence on what the adaptive law meets at 1 ms is that file's verdict."""
    from pathlib import Path

    from cosim.reproduction.robustness_targets import load_targets

    root = Path(__file__).resolve().parents[2]
    shipped = load_targets(None)
    table = "\n".join(shipped["table"])
    for page in ("README.md", "docs/robustness.md"):
        assert table in (root / page).read_text(), page
    met = sorted(e["row"] for e in shipped["entries"] if e["controller"] == "adaptive" and e["step_size"] == 1e-3 and e["met"])
    assert met == [1, 2, 3, 5, 6]
    assert "At 1 ms the adaptive law meets rows 1, 2, 3, 5 and 6" in (root / "README.md").read_text()
