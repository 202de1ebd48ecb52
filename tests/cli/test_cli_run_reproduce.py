"""``hopper-cosim run`` from any folder, and ``reproduce`` writing all its files."""

import json
import os
import subprocess

import numpy as np
import pytest
from support.commands import console
from support.reproduction_shape import RECORDED, differences, shape_of

from controller import NominalHopper
from cosim.cli import main

T = NominalHopper().period


@pytest.fixture
def build_env(tmp_path_factory, built_fmus, monkeypatch):
    folder = next(iter(built_fmus.values())).parent
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(folder))
    return {**os.environ, "HOPPER_COSIM_BUILD_DIR": str(folder)}


def test_run_soft_from_another_folder(tmp_path, build_env):
    run = subprocess.run([console(), "run", "soft", "--controller", "force", "--step-size", "1e-3", "--output", "soft.csv"],
                         cwd=tmp_path, env=build_env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    with open(tmp_path / "soft.csv") as stream:
        header = stream.readline().strip().split(",")
    data = np.loadtxt(tmp_path / "soft.csv", delimiter=",", skiprows=1)
    assert header[0] == "time" and "plant.body_height" in header and "controller.motor_torque" in header
    assert all("." in name for name in header[1:])
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(3 * T, abs=1e-12)
    assert np.allclose(np.diff(t[:-1]), 1e-3, rtol=0, atol=1e-12)
    # A row at t holds the values at t: the plant's touchdown count rises on the row after the event.
    touchdowns = data[:, header.index("plant.touchdown_count")]
    first = np.argmax(touchdowns > 0)
    assert t[first - 1] < data[first, header.index("plant.last_touchdown_time")] <= t[first]


def test_run_refuses_bad_options(tmp_path, build_env, capsys):
    assert main(["run", "soft", "--set", "plant.body_mas=3", "--output", str(tmp_path / "x.csv")]) == 2
    assert "did you mean 'body_mass'" in capsys.readouterr().err
    assert main(["run", "soft", "--fmu", "controler=x.fmu", "--output", str(tmp_path / "x.csv")]) == 2
    assert "no component 'controler'" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_reproduce_writes_figures_metrics_and_report(reproduction):
    reproduction = reproduction.result()
    out = reproduction.out_dir
    assert reproduction.code == 0
    # Laid out as figure_png lays it out, no legend covers any axes' plotting area; the time of a
    # disturbance is shaded on every axis of the drop and soft figures.
    assert [title for record in reproduction.figures for title in record["covered"]] == []
    assert [record["shaded"] for record in reproduction.figures if record["shaded"] is not None] == [True] * 6
    printed = reproduction.out
    # Every stage that takes a while shows its runs, each under its own name, and the log says
    # when each stage was done (times since the start, not per stage).
    for line in ("co-simulation runs: 39/39 runs", "reference runs: 9/9 runs", "reference sweeps: 86/86 runs"):
        assert line in reproduction.err, reproduction.err
    assert "co-simulation: 9 runs at h = 0.001 s (done at " in printed
    # Both verdicts per claim and controller, the reference's and the co-simulation's: claim 1
    # differs for the thesis law, holds in both for the predictive law.
    assert "thesis: reference" in printed and "predictive: co-sim h = 0.001 s" in printed
    assert any(line.split()[:6] == ["1", "reproduced", "NOT", "reproduced", "reproduced", "reproduced"] for line in printed.splitlines())
    names = {p.name for p in out.iterdir()}
    for figure in ("fig6_1_drop_com.png", "fig6_2_drop_toe_force.png", "fig6_3_drop_motor.png",
                   "fig6_4_soft_com.png", "fig6_5_soft_toe_force.png", "fig6_6_soft_motor.png"):
        assert figure in names and (out / figure).stat().st_size > 10_000
    data = json.loads((out / "metrics.json").read_text())
    assert set(data["runs"]) == {f"{s}/{c}" for s in ("undisturbed", "drop", "soft") for c in ("passive", "force", "predictive")}
    assert data["runs"]["drop/passive"]["cosim"]["hops"][1]["peak_force"] == pytest.approx(607.78, abs=0.01)
    claims = {c["number"]: c["holds"] for c in data["claims"]["force"]["reference"]}
    assert set(claims) == {"1", "2", "3", "4", "5", "6", "7a", "7b"}
    assert claims["2"] and claims["4"]  # the passive claims follow from the analytic hopper
    predictive = {c["number"]: c["holds"] for c in data["claims"]["predictive"]["cosim"]}
    assert predictive["1"] and predictive["3"] and predictive["5"]
    # The sampled reference of the predictive law runs the same law on an independent plant:
    # the co-simulation agrees with it to the solver's tolerance.
    for scenario in ("undisturbed", "drop", "soft"):
        assert data["cosim_vs_reference"][f"{scenario}/predictive"]["max_body_error_mm"] < 1e-6
    targets = {row["name"]: row for row in data["targets"]["rows"]}
    assert targets["undisturbed: max |y - y_passive| [mm]"]["new_1ms"] <= 0.1
    assert targets["undisturbed: |W+| + |W-| of the motor [J]"]["new_1ms"] <= 0.01
    assert all(row["beats_thesis_4ms"] for row in data["targets"]["rows"])
    largest = {name: sweep["largest_rejecting_step"] for name, sweep in data["step_sweep"].items()}
    assert largest["predictive"] > largest["force"]
    report = (out / "report.md").read_text()
    # Its wording, tables, verdicts, keys and figures are the ones recorded (numbers aside).
    found = shape_of(out, [record["shape"] for record in reproduction.figures])
    changed = differences(found, json.loads(RECORDED.read_text()))
    assert not changed, ("the reproduction's output changed shape; if that was meant, run "
                         "`python tests/support/reproduction_shape.py` and read its diff:\n" + "\n".join(changed))
    # Its sections, each heading a line of its own, in the order docs/reproduction.md describes them.
    assert [line for line in report.splitlines() if line.startswith("#")] == [
        "# Reproduction of Koepl (2009), chapter 6, and a predictive law beyond it", "## The thesis's claims", "## Runs",
        "## Co-simulation versus the monolithic reference", "## Physically invalid states", "## Default gains: the sweep",
        "## Reflected inertia", "## The predictive law: its targets", "## The predictive law: its sweep", "### Reflected inertia",
        "## Communication step", "### Thesis law", "### Predictive law", "## The laws on an uncertain robot: the robustness targets",
        "## Figures"]
    assert "Criterion:" in report and "What stands in the way on the drop" in report
    # The runs table: a peak force per hop for every run (numbers, not a placeholder).
    runs = report.split("\n## Runs\n", 1)[1].split("\n## ", 1)[0].splitlines()
    rows = [line for line in runs if line.startswith("| ") and not line.startswith(("| run |", "|---"))]
    assert len(rows) >= 9 and all(float(row.split("|")[3].split()[0]) > 0 for row in rows)
    assert not any(name.endswith(".part") for name in names)
    # The defaults are the sweep's best point (the report would say otherwise).
    assert "The defaults are this point." in report
    # Every sweep point says which gain-dependent claims hold, and the report sums it up.
    assert all(set(p["claims"]) == {"3", "5", "6", "7a", "7b"} for p in data["gain_sweep"]["points"])
    # The README: no swept gain makes every gain-dependent claim hold (7b holds at none); the
    # report must say so, and would say "Every claim ... holds at" if one did.
    assert not any(all(p["claims"].values()) for p in data["gain_sweep"]["points"])
    assert "makes every claim hold.**" in report and "Every claim (with 1, 2 and 4" not in report
    # The claims table's verdict cells are the claims' verdicts, column by column (each law's
    # reference, then its co-simulation), read back from the report as a reader sees them.
    table = report.split("## The thesis's claims", 1)[1].split("\n\n")[2].splitlines()
    header = [cell.strip() for cell in table[0].strip("|").split("|")]
    assert header[3:9] == ["measured (thesis law, reference)", "thesis law: reference", "thesis law: co-simulation",
                           "measured (predictive law, reference)", "predictive law: reference", "predictive law: co-simulation"]
    for line in table[2:]:
        cells = [cell.strip() for cell in line.replace("\\|", "/").strip("|").split("|")]
        number = cells[0]
        for column, (law, source) in enumerate([("force", "reference"), ("force", "cosim"), ("predictive", "reference"),
                                                ("predictive", "cosim")]):
            claim = next(c for c in data["claims"][law][source] if c["number"] == number)
            cell = cells[4 + column + (column >= 2)]
            assert ("not " not in cell) is claim["holds"], (number, law, source, cell)
    # The robustness targets: the shipped table with where it was measured, and row 1 measured
    # again here for the thesis and adaptive laws (the adaptive law within its bounds).
    assert "## The laws on an uncertain robot: the robustness targets" in report
    assert "| # | case | h | target | thesis law | adaptive law |" in report and "robustness-targets" in report
    live = data["robustness_targets"]["row_1_now"]["adaptive"]
    assert live["undisturbed_mm"] <= 0.1 and live["undisturbed_work_J"] <= 0.01 and live["drop_mm"] <= 11.6 and live["soft_mm"] <= 1.1
    assert live["drop_mm"] == pytest.approx(11.555, abs=0.005)
