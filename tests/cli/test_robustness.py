"""Robustness studies: the box's cases, the judgement of each run, the command's output, and its
refusal of bad input before the first run."""

from __future__ import annotations

import csv
import math
import shutil

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import SystemDescriptionError
from cosim.studies.robustness import corner_cases, parse_vary, sample_cases


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def rows(folder) -> list[dict]:
    with open(folder / "robustness.csv") as stream:
        return list(csv.DictReader(stream))


# -- the box -------------------------------------------------------------------------------------
def test_a_range_is_lo_hi_or_one_value_and_bad_ranges_are_each_named():
    assert parse_vary(["plant.body_mass=9:11", "sensors.spring_deflection_offset=-1e-4:1e-4", "plant.gear_ratio=17"]) == {
        "plant.body_mass": (9.0, 11.0), "sensors.spring_deflection_offset": (-1e-4, 1e-4), "plant.gear_ratio": (17.0, 17.0)}
    with pytest.raises(SystemDescriptionError) as raised:
        parse_vary(["plant.body_mass=11:9", "plant.spring_stiffness=a:b", "body_mass=9:11", "plant.x=1:2:3", "plant.y=0:inf"])
    problems = raised.value.problems
    assert problems == ["--vary plant.body_mass=11:9: the range is inverted (11 > 9); give it as 9:11",
                        "--vary plant.spring_stiffness=a:b: 'a:b' is not LO:HI with two numbers",
                        "--vary body_mass=9:11: expected INST.VAR=LO:HI (or INST.VAR=VALUE)",
                        "--vary plant.x=1:2:3: '1:2:3' has more than two ends; expected LO:HI",
                        "--vary plant.y=0:inf: the ends must be finite numbers"]


def test_corners_are_every_combination_of_the_ends():
    box = {"a": (1.0, 2.0), "b": (-1.0, 1.0), "c": (5.0, 5.0)}
    corners = corner_cases(box)
    assert len(corners) == 4 and {(c["a"], c["b"], c["c"]) for c in corners} == {(1, -1, 5), (1, 1, 5), (2, -1, 5), (2, 1, 5)}


def test_a_latin_hypercube_puts_one_sample_in_each_stratum_of_each_range_and_is_seeded():
    box = {"a": (9.0, 11.0), "b": (-1e-4, 1e-4)}
    samples = sample_cases(box, 50, "lhs", seed=3)
    for name, (low, high) in box.items():
        strata = sorted(int((s[name] - low) / (high - low) * 50) for s in samples)
        assert strata == list(range(50)), name
    assert sample_cases(box, 50, "lhs", seed=3) == samples and sample_cases(box, 50, "lhs", seed=4) != samples
    uniform = sample_cases(box, 2000, "uniform", seed=3)
    values = np.array([s["a"] for s in uniform])
    assert values.min() >= 9 and values.max() <= 11 and abs(values.mean() - 10) < 4 * (2 / math.sqrt(12)) / math.sqrt(2000)


# -- the command ---------------------------------------------------------------------------------
# The table of the issue that asked for this command (CoM deviation from the nominal hopper, the
# controllers keeping their 10 kg, 10 kN/m model; undisturbed, 1 ms, Gauss-Seidel, three hops).
TABLE = [
    ("plant.body_mass=11", {"force": (276.3, "actuator out of travel, body below ground"),
                            "predictive": (532.1, "actuator out of travel, body below ground")}),
    ("plant.spring_stiffness=9000", {"force": (211.5, "actuator out of travel, body below ground"),
                                     "predictive": (563.9, "actuator out of travel, body below ground")}),
    ("plant.body_mass=9", {"force": (910.7, "spring bottomed, actuator out of travel"), "predictive": (103.2, "survived")}),
    # +0.1 N on the force measurement: 1e-5 m of spring deflection at 10 kN/m.
    ("sensors.spring_deflection_offset=1e-5", {"force": (14.96, "survived"),
                                               "predictive": (241.8, "actuator out of travel, body below ground")}),
]


@pytest.mark.parametrize("vary, expected", TABLE, ids=[row[0] for row in TABLE])
def test_the_command_reproduces_the_table_of_controllers_on_a_wrong_model(tmp_path, build_env, capsys, vary, expected):
    assert main(["robustness", "--vary", vary, "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for row in rows(tmp_path):
        deviation, why = expected[row["controller"]]
        assert float(row["max_com_deviation_mm"]) == pytest.approx(deviation, abs=0.05 if deviation < 100 else 0.5)
        assert row["survived"] == ("1" if why == "survived" else "0")
        assert f"corner 0: {vary.replace('=1e-5', '=1e-05')}: " in out and why in out


def test_a_study_of_corners_and_samples_writes_its_table_summary_and_figures(tmp_path, build_env, capsys):
    arguments = ["robustness", "--controller", "force", "--scenario", "drop", "--vary", "plant.body_mass=9.8:10.2",
                 "--vary", "sensors.spring_deflection_offset=-1e-5:1e-5", "--set", "sensors.spring_deflection_noise=5e-5",
                 "--samples", "6", "--processes", "2", "--out-dir", str(tmp_path)]
    assert main(arguments) == 0
    out = capsys.readouterr().out
    table = rows(tmp_path)
    assert [r["case"] for r in table] == ["corner"] * 4 + ["sample"] * 6
    assert {"plant.body_mass", "sensors.spring_deflection_offset", "survived", "physically_valid", "fallen", "max_com_deviation_mm",
            "apex_error_mm", "period_error_ms", "motor_positive_work_J", "time_in_saturation_s"} <= set(table[0])
    deviations = np.array([float(r["max_com_deviation_mm"]) for r in table])
    p50, p90 = np.percentile(deviations, [50, 90])
    survived = sum(r["survived"] == "1" for r in table)
    line = f"| force | drop | 10 | {survived} | {100 * survived / 10:.1f} % | {p50:.3g} / {p90:.3g} / {deviations.max():.3g} |"
    assert line in out and line in (tmp_path / "summary.md").read_text()
    assert (tmp_path / "survival.png").stat().st_size > 10_000 and (tmp_path / "deviation.png").stat().st_size > 10_000
    # The same study again gives the same rows (seeded samples, seeded noise), wall time aside.
    again = tmp_path / "again"
    assert main([*arguments[:-1], str(again)]) == 0
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in table]
    assert [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(again)] == strip


def test_an_external_controller_fmu_is_judged_like_ours(tmp_path, build_env, built_fmus, capsys):
    shutil.copy(built_fmus["ForceController"], tmp_path / "TheirController.fmu")
    common = ["--vary", "plant.body_mass=9.5:10.5", "--scenario", "soft"]
    assert main(["robustness", "--controller", "force", *common, "--out-dir", str(tmp_path / "ours")]) == 0
    assert main(["robustness", "--controller", "force", "--fmu", f"controller={tmp_path / 'TheirController.fmu'}", *common,
                 "--out-dir", str(tmp_path / "theirs")]) == 0
    strip = lambda table: [{k: v for k, v in r.items() if k not in ("wall_time_s", "controller")} for r in table]  # noqa: E731
    assert not [r["error"] for r in rows(tmp_path / "theirs") if r["error"]]
    assert strip(rows(tmp_path / "theirs")) == strip(rows(tmp_path / "ours"))
    # Named by its file, not as the shipped controller whose system it went into.
    assert {r["controller"] for r in rows(tmp_path / "theirs")} == {"controller=TheirController.fmu"}
    assert {r["controller"] for r in rows(tmp_path / "ours")} == {"force"}


def test_a_swapped_controller_is_one_study_whatever_the_default_controllers(tmp_path, build_env, built_fmus, capsys):
    # Without --controller the study would run force and predictive, both with the swap: the
    # same runs twice under our names. It runs the user's controller once, in the force system.
    shutil.copy(built_fmus["ForceController"], tmp_path / "TheirController.fmu")
    common = ["--vary", "plant.body_mass=9.5:10.5", "--fmu", f"controller={tmp_path / 'TheirController.fmu'}"]
    assert main(["robustness", *common, "--out-dir", str(tmp_path / "one")]) == 0
    assert [r["controller"] for r in rows(tmp_path / "one")] == ["controller=TheirController.fmu"] * 2
    assert main(["robustness", *common, "--controller", "force", "--controller", "predictive", "--out-dir", str(tmp_path / "two")]) == 2
    assert "replaces the controller: give at most one --controller" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, message", [
    (["--vary", "plant.body_mas=9:11"], "--vary plant.body_mas=9:11: plant has no variable 'body_mas' (did you mean 'body_mass'?)"),
    (["--vary", "plant.body_mass=11:9"], "the range is inverted (11 > 9); give it as 9:11"),
    (["--vary", "plant.body_mass=9:11", "--scenario", "dorp"], "unknown scenario 'dorp' (did you mean 'drop'?)"),
    (["--vary", "plant.body_mass=-1:11"], "--vary plant.body_mass=-1:11: plant refused its start values"),
    (["--vary", "sensors.spring_deflection_noise=-1:0"], "sensors refused its start values"),
    (["--vary", "plant.body_mass=9:11", "--controller", "forse"], "--controller 'forse': unknown (did you mean 'force'?)"),
    ([], "--vary: give at least one range to vary"),
    (["--vary", "plant.body_mass=9:11", "--no-corners"], "--no-corners without --samples N: no case would run"),
    (["--terrain-seeds", "0..3"], "--terrain-seeds needs --scenario random (random terrain), not undisturbed"),
    (["--scenario", "random", "--terrain-seeds", "0..3", "--vary", "plant.body_mass=9:11", "--samples", "3", "--no-corners"],
     "--terrain-seeds with --vary pairs sample i with seed i: give --no-corners and --samples 4 (one sample per seed), not 3 sample(s)"),
    (["--scenario", "random", "--terrain-seeds", "0..3", "--vary", "plant.body_mass=9:11", "--samples", "4"],
     "give --no-corners and --samples 4 (one sample per seed), not the corners and 4 sample(s)"),
    (["--scenario", "random", "--terrain-seeds", "3..x"], "--terrain-seeds '3..x': expected FIRST..LAST or a comma list of integers"),
])
def test_bad_input_is_refused_before_the_first_run(tmp_path, build_env, capsys, arguments, message):
    assert main(["robustness", *arguments, "--out-dir", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_sample_count_of_zero_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["robustness", "--vary", "plant.body_mass=9:11", "--samples", "0", "--out-dir", str(tmp_path)])
    assert stop.value.code == 2 and "argument --samples: must be >= 1, got '0'" in capsys.readouterr().err


def test_run_takes_a_number_of_hops(tmp_path, build_env, capsys):
    from cosim.hopper.model import nominal_from_start_values
    from cosim.result import load_result

    assert main(["run", "undisturbed", "--hops", "5", "--set", "plant.body_mass=12", "--output", str(tmp_path / "five.csv")]) == 0
    period = nominal_from_start_values({"body_mass": 12.0}).period
    assert load_result(tmp_path / "five.csv").time[-1] == pytest.approx(5 * period, abs=1e-12)


def test_terrain_seeds_give_one_case_per_seed_or_pair_them_with_the_samples(tmp_path, build_env, capsys):
    """Alone, each seed is one run of the nominal robot on its terrain; with a box, sample i runs on
    seed i. The seed is a column of the table and names the worst runs."""
    common = ["--scenario", "random", "--controller", "adaptive", "--stop-time", "0.6", "--set", "ground.terrain_hops=3"]
    assert main(["robustness", *common, "--terrain-seeds", "4..6", "--out-dir", str(tmp_path / "seeds")]) == 0
    found = rows(tmp_path / "seeds")
    assert [(r["case"], r["ground.terrain_seed"]) for r in found] == [("seed", "4"), ("seed", "5"), ("seed", "6")]
    assert "seed 0: ground.terrain_seed=4: " in capsys.readouterr().out
    assert main(["robustness", *common, "--terrain-seeds", "7,9", "--vary", "plant.body_mass=9:11", "--samples", "2",
                 "--no-corners", "--out-dir", str(tmp_path / "paired")]) == 0
    paired = rows(tmp_path / "paired")
    assert [(r["case"], r["ground.terrain_seed"]) for r in paired] == [("sample", "7"), ("sample", "9")]
    masses = [float(r["plant.body_mass"]) for r in paired]
    assert len(set(masses)) == 2 and all(9.0 <= m <= 11.0 for m in masses)
