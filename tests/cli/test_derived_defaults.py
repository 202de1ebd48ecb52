"""Defaults derived from other inputs, tested with those inputs off their defaults: the stop time
is three nominal periods of the plant the run was given (``--set plant.*``), in ``run``, in each run
of a grid sweep, and in what ``export-ssp`` and ``export-fmu`` write."""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
import zipfile

import pytest

from cosim.analysis.metrics import compute_metrics
from cosim.cli import main
from cosim.hopper.model import nominal_from_start_values
from cosim.result import load_result

HEAVY = nominal_from_start_values({"body_mass": 20.0})  # three periods: 1.2674 s, against 1.0990 s at 10 kg


@pytest.fixture(autouse=True)
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def test_a_run_lasts_three_periods_of_the_plant_it_was_given(tmp_path):
    assert 3 * HEAVY.period == pytest.approx(1.2674, abs=1e-4)
    assert main(["run", "undisturbed", "--set", "plant.body_mass=20", "--output", str(tmp_path / "heavy.csv")]) == 0
    assert load_result(tmp_path / "heavy.csv").time[-1] == pytest.approx(3 * HEAVY.period, abs=1e-12)


def test_each_run_of_a_grid_lasts_three_periods_of_its_own_plant(tmp_path):
    """The grid's 20 kg run is the run of ``run --set plant.body_mass=20``: the same hops and the
    same motor work (a run cut at 10 kg's three periods would have neither)."""
    assert main(["sweep", "undisturbed", "--grid", "plant.body_mass=8,20", "--out-dir", str(tmp_path / "grid")]) == 0
    with open(tmp_path / "grid" / "sweep.csv") as stream:
        rows = {float(r["plant.body_mass"]): r for r in csv.DictReader(stream)}
    for mass in (8.0, 20.0):
        out = tmp_path / f"run{mass:g}.csv"
        assert main(["run", "undisturbed", "--set", f"plant.body_mass={mass:g}", "--output", str(out)]) == 0
        result = load_result(out)
        assert result.time[-1] == pytest.approx(3 * nominal_from_start_values({"body_mass": mass}).period, abs=1e-12)
        metrics = compute_metrics(result, nominal_from_start_values({}), 25.0)
        assert int(rows[mass]["hops"]) == len(metrics.hops)
        assert float(rows[mass]["motor_positive_work"]) == pytest.approx(metrics.motor_positive_work, rel=1e-12)


def test_the_exports_carry_the_stop_time_of_the_plant_they_were_given(tmp_path):
    ssp = tmp_path / "heavy.ssp"
    assert main(["export-ssp", "--scenario", "drop", "--set", "plant.body_mass=20", "--output", str(ssp)]) == 0
    root = ET.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    default = root.find("{http://ssp-standard.org/SSP1/SystemStructureDescription}DefaultExperiment")
    assert float(default.get("stopTime")) == pytest.approx(3 * HEAVY.period, abs=1e-12)
    fmu = tmp_path / "Heavy.fmu"
    assert main(["export-fmu", "--scenario", "drop", "--coupling", "jacobi", "--set", "plant.body_mass=20", "--output", str(fmu)]) == 0
    description = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    # The container steps whole steps: the last one before the three periods.
    assert float(description.find("DefaultExperiment").get("stopTime")) == pytest.approx(1.267, abs=1e-12)
