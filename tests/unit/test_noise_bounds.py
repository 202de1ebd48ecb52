"""Figures that are numerical noise are printed and checked as bounds (docs/testing.md, "Noise
is quoted as a bound").

A number below what its computation resolves changes from one machine to another: the
reference's residue at rtol 1e-9, or the rounding of a step split in two. These tests hold each
such bound that the docs and the report print. They also show that the number is noise: it falls
with the solver's tolerance.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.analysis.reference import ReferenceOptions
from cosim.analysis.resolution import REFERENCE_RESOLUTION, at_resolution
from cosim.studies.gains import ReferenceJob, run_reference_job

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def test_a_number_below_the_floor_is_printed_as_a_bound_and_others_as_themselves():
    assert at_resolution(5.92e-12, 1e-10) == "< 1e-10"
    assert at_resolution(-5.92e-12, 1e-10) == "< 1e-10"
    assert at_resolution(1e-10, 1e-10) == "1e-10"  # at the floor it is resolved
    assert at_resolution(7.3761, 1e-5, ".4g") == "7.376"
    assert at_resolution(1.8e-7, 0.0) == "1.8e-07"  # an exact computation has no floor


def _claim_one_of_the_reference(options: ReferenceOptions) -> tuple[float, float]:
    """Claim 1 of the thesis law in the reference: max |y_force - y_passive| [mm], motor work [J]."""
    force, force_metrics, *_ = run_reference_job(ReferenceJob("undisturbed", "force", options=options))
    passive, *_ = run_reference_job(ReferenceJob("undisturbed", "passive", options=options))
    deviation = np.abs(force["plant.body_height"] - np.interp(force.time, passive.time, passive["plant.body_height"])).max()
    return 1e3 * float(deviation), force_metrics.motor_positive_work - force_metrics.motor_negative_work


def test_claim_one_of_the_reference_is_noise_below_its_floor_and_the_report_says_so(reproduction):
    run = reproduction.result()
    data = json.loads((run.out_dir / "metrics.json").read_text())
    claim = next(c for c in data["claims"]["force"]["reference"] if c["number"] == "1")
    deviation, work = claim["values"]["max_deviation_mm"], claim["values"]["motor_work_J"]
    # The floors are far above the noise, so another machine stays below them too (the work
    # was 5.9e-12 J in one environment of the project machine and 1.1e-11 J in CI's).
    assert 0 <= deviation < REFERENCE_RESOLUTION.length_mm / 17 and abs(work) < REFERENCE_RESOLUTION.work_j / 5
    assert claim["measured"] == "max |dy| < 1e-05 mm, |W+| + |W-| < 1e-10 J"
    # Ten times looser, the solver leaves about ten times more: the figure is the solver's, not the law's.
    looser_deviation, looser_work = _claim_one_of_the_reference(ReferenceOptions(rtol=1e-8, atol=1e-10))
    assert looser_deviation > 4 * deviation and abs(looser_work) > 2 * abs(work)
    # The report prints the bound in claim 1 and claim 6, and the reference's resolution in the error table.
    report = (run.out_dir / "report.md").read_text()
    assert "max \\|dy\\| < 1e-05 mm, \\|W+\\| + \\|W-\\| < 1e-10 J" in report
    assert "undisturbed motor work < 1e-10 J" in report
    rows = {line.split(" | ")[0].strip("| "): line for line in report.splitlines() if re.match(r"\| \w+/\w+ \| ", line)}
    errors = data["cosim_vs_reference"]
    for name in ("undisturbed/passive", "drop/passive", "soft/passive", "undisturbed/predictive", "drop/predictive"):
        assert errors[name]["max_body_error_mm"] < REFERENCE_RESOLUTION.length_mm
        assert rows[name].startswith(f"| {name} | < 1e-05 / < 1e-05 | < 1e-05 | < 1e-05 / < 1e-05 |"), rows[name]
    # A result is printed as itself: the thesis law's coupling error at 1 ms.
    assert rows["undisturbed/force"].startswith(f"| undisturbed/force | {errors['undisturbed/force']['max_body_error_mm']:.4g} / ")


@pytest.fixture(scope="module")
def early_return():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import measure_early_return
    finally:
        sys.path.remove(str(BENCHMARKS))
    return measure_early_return


@pytest.mark.parametrize("kind", ["force", "predictive", "adaptive"])
def test_early_return_changes_the_runs_by_less_than_the_bounds_docs_fmus_quotes(early_return, kind):
    # docs/fmus.md ("Early return and event mode") and the README: below 1e-10 m, 1e-9 rad,
    # 1e-8 N.m and 1e-11 s, each ten times what was measured.
    for scenario in ("undisturbed", "drop", "soft"):
        found = early_return.differences(kind, scenario)
        assert found["body_height"] < 1e-10 and found["motor_angle"] < 1e-9, (scenario, found)
        assert found["torque"] < 1e-8 and found["touchdowns"] < 1e-11, (scenario, found)
        if scenario != "undisturbed":
            assert found["earlier"] and max(found["earlier"]) > 2e-4  # the ground did move earlier, by a quarter step
