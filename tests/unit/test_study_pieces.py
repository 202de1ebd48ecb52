"""The studies' smaller pieces, each on inputs made here: the reference gain sweeps, the
``--grid`` grammar, the robustness summary's text, the targets table's cells, a task's FMU
swaps and the progress a sweep reports.
"""

from __future__ import annotations

import pytest
from support.executors import RunsHere

from cosim.errors import SystemDescriptionError
from cosim.studies import gains
from cosim.studies.gains import ReferenceJob, gain_sweep, inertia_sweep, run_jobs, run_reference_job, sweep_jobs


def test_a_gain_sweep_runs_the_passive_hopper_then_each_points_drop_and_soft_run():
    executor = RunsHere()
    points, best = gain_sweep([10.0, 20.0], [5.0], inertia=0.5, executor=executor)
    assignments = ("plant.reflected_inertia=0.5", "controller.reflected_inertia=0.5")
    assert [(j.scenario, j.controller, j.assignments, j.bandwidths) for j in executor.tasks] == [
        ("drop", "passive", (), None), ("soft", "passive", (), None),
        ("drop", "force", assignments, (10.0, 5.0)), ("soft", "force", assignments, (10.0, 5.0)),
        ("drop", "force", assignments, (20.0, 5.0)), ("soft", "force", assignments, (20.0, 5.0))]
    outcomes = [run_reference_job(job) for job in executor.tasks]
    for point, drop, soft in zip(points, outcomes[2::2], outcomes[3::2]):
        assert point.drop.max_body_error_mm == drop[1].max_body_error_mm and point.soft.max_body_error_mm == soft[1].max_body_error_mm
        assert point.drop_ratio == drop[1].max_body_error_mm / outcomes[0][1].max_body_error_mm
        assert point.soft_ratio == soft[1].max_body_error_mm / outcomes[1][1].max_body_error_mm
        assert set(point.claims) == {"3", "5", "6", "7a", "7b"}
    assert [(p.force_hz, p.retract_hz, p.reflected_inertia, p.controller) for p in points] == [
        (10.0, 5.0, 0.5, "force"), (20.0, 5.0, 0.5, "force")]
    assert best is min(points, key=lambda p: (round(p.score, 6), p.motor_work))
    # The thesis law's bandwidths are its force and retract loops, at the point's inertia.
    assert outcomes[4][2] == outcomes[2][2].with_bandwidths(20.0, 5.0) and outcomes[2][2].reflected_inertia == 0.5


class Stop(Exception):
    pass


def test_a_predictive_job_sets_its_force_and_com_bandwidths(monkeypatch):
    seen = []

    def simulate(plant, schedule, controller, stop, options):
        seen.append((controller, stop, options))
        raise Stop

    monkeypatch.setattr(gains, "simulate_reference", simulate)
    with pytest.raises(Stop):
        run_reference_job(ReferenceJob("drop", "predictive", (), (40.0, 3.0)))
    controller, stop, options = seen[0]
    assert (type(controller).__name__, controller.force_bandwidth, controller.com_bandwidth) == ("PredictiveControllerParameters", 40.0, 3.0)
    with pytest.raises(Stop):
        run_reference_job(ReferenceJob("drop", "force", (), (40.0, 3.0)))
    assert seen[1][0] == seen[1][0].with_bandwidths(40.0, 3.0)  # the thesis law's two loops


def test_an_inertia_sweep_runs_the_law_it_is_given_at_each_inertia():
    executor = RunsHere(lambda job: (_ for _ in ()).throw(Stop()))
    with pytest.raises(Stop):
        inertia_sweep([0.1, 0.3], 40.0, 3.0, executor=executor, controller="predictive")
    assert [(j.controller, j.bandwidths, j.assignments[0]) for j in executor.tasks[2:]] == [
        ("predictive", (40.0, 3.0), f"plant.reflected_inertia={inertia}") for inertia in (0.1, 0.1, 0.3, 0.3)]


def test_jobs_run_on_local_workers_come_back_in_job_order(monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_PROCESSES", "2")
    jobs = sweep_jobs([], "force")  # the two passive runs, the fastest there are
    here = [run_reference_job(job) for job in jobs]
    there = run_jobs(jobs)
    assert [outcome[1].max_body_error_mm for outcome in there] == [outcome[1].max_body_error_mm for outcome in here]
    assert [outcome[0] for outcome in there] == [None, None]  # results not kept: only metrics cross back


def test_every_bad_grid_is_named_at_once():
    from cosim.studies.grid import parse_grid

    assert parse_grid(["plant.body_mass=9,10, 11,", "controller.force_kp=80"]) == {
        "plant.body_mass": [9.0, 10.0, 11.0], "controller.force_kp": [80.0]}
    with pytest.raises(SystemDescriptionError) as raised:
        parse_grid(["plant.body_mass=", "body_mass=1,2", "plant.gravity", "plant.x=1"])
    problems = raised.value.problems
    assert len(problems) == 3, problems
    assert problems[0] == "--grid 'plant.body_mass=': expected instance.variable=V1,V2,..."
    assert all("V1,V2,..." in p for p in problems), problems


def test_a_label_has_its_unit_only_when_there_is_one():
    from cosim.studies.grid import _label

    assert _label("plant.body_mass", {"plant.body_mass": "kg"}) == "plant.body_mass [kg]"
    assert _label("plant.seed", {}) == "plant.seed"


def robustness_row(index, deviation, **values):
    return {"controller": "thesis", "scenario": "random", "case": "sample", "index": index, "survived": 1, "physically_valid": 1,
            "fallen": 0, "body_below_ground_s": 0.0, "actuator_out_of_travel_s": 0.0, "max_com_deviation_mm": deviation,
            "apex_error_mm": 0.0, "period_error_ms": 0.0, "error": "", "wall_time_s": 0.1, **values}


def test_a_study_with_nothing_to_vary_names_its_worst_runs_by_case_alone(tmp_path):
    from cosim.studies.robustness import format_summary, summarize, write_robustness

    study = {"rows": [robustness_row(0, 1.0), robustness_row(1, 2.0)], "box": {}, "controllers": ["thesis"],
             "scenarios": ["random"], "samples": 2, "sampling": "lhs", "seed": 3, "corners": True, "step_size": 1e-3,
             "coupling": "jacobi", "terrain_seeds": None}
    lines = format_summary(study, summarize(study))
    assert lines[-2:] == ["  sample 1: 2 mm, survived", "  sample 0: 1 mm, survived"]
    summary = write_robustness(study, summarize(study), tmp_path)[1].read_text()
    assert summary.splitlines()[2] == "Box: . Cases: the corners and 2 samples (lhs, seed 3). Step 0.001 s, jacobi."


def test_the_targets_table_says_what_each_row_measured():
    from cosim.studies.targets import _cell

    assert _cell({"row": 1, "undisturbed_mm": 0.0512, "undisturbed_work_J": 0.0081, "drop_mm": 9.123, "soft_mm": 1.234}) == \
        "0.0512 mm, 0.0081 J; drop 9.123 mm; soft 1.23 mm"
    assert _cell({"row": 3, "meeting": 60, "runs": 64, "valid": 63, "apex_max_mm": 1.5, "period_max_ms": 1.25}) == \
        "60/64 meet (63 valid); apex <= 1.5 mm, period <= 1.25 ms"
    assert _cell({"row": 4, "by_scenario": {"drop": {"meeting": 2, "runs": 4, "valid": 3, "deviation_max_mm": 12.5, "apex_max_mm": 2.0}}}) == \
        "drop: 2/4 meet (3 valid), CoM <= 12.5 mm, apex <= 2 mm"
    assert _cell({"row": 5, "valid": 96, "runs": 100}) == "96/100 valid"


def test_a_task_runs_the_fmus_its_bundle_ships_for_its_swapped_components(tmp_path):
    from cosim.studies.tasks import CosimTask, task_system

    task = CosimTask("drop", "force", 1e-3, fmus=(("controller", "MyController.fmu"),))
    system = task_system(task, tmp_path)
    fmus = {component.name: component.fmu for component in system.components}
    assert fmus["controller"] == str(tmp_path / "MyController.fmu")
    assert fmus["plant"] == str(tmp_path / "HopperPlant.fmu")  # the bundle's built FMUs, not builtin: names


def negated(task, fmu_folder):
    return -task


def test_a_sweep_reports_each_result_as_it_is_gathered():
    from cosim.studies.executors import LocalExecutor

    said = []
    with LocalExecutor(None, 1) as executor:
        executor.progress = lambda done, total, result: said.append((done, total, result))
        futures = [executor.submit(negated, -n) for n in (3, 4)]
        assert executor.gather(futures) == [3, 4]
    assert said == [(1, 2, 3), (2, 2, 4)]


def test_the_robustness_figures_show_each_run_where_it_fell_and_each_bin_of_the_box():
    import numpy as np
    from matplotlib.colors import to_hex

    from cosim.studies.robustness import _deviation_figure, _survival_figure

    rows = [robustness_row(i, 1.0 + i, survived=int(i % 3 != 0), **{"plant.body_mass": 9.0 + 0.2 * i}) for i in range(10)]
    study = {"rows": rows, "box": {"plant.body_mass": (9.0, 11.0)}, "controllers": ["thesis"], "scenarios": ["random"],
             "terrain_seeds": None}
    deviation = _deviation_figure(study).axes[0]
    crosses, dots = deviation.collections[-1], deviation.collections[-2]
    assert to_hex(crosses.get_facecolor()[0]) == "#ff0000" and to_hex(dots.get_facecolor()[0]) == to_hex("tab:blue")
    assert sorted(crosses.get_offsets()[:, 1]) == [1.0, 4.0, 7.0, 10.0]  # the runs that did not survive
    assert sorted(dots.get_offsets()[:, 1]) == [2.0, 3.0, 5.0, 6.0, 8.0, 9.0]
    survival = _survival_figure(study).axes[0]
    (line,) = survival.get_lines()
    assert np.allclose(line.get_xdata(), 9.0 + (np.arange(6) + 0.5) / 3)  # six bins over the box
    assert survival.get_xlabel() == "plant.body_mass" and survival.get_ylabel() == "survived [%]"
    formatter = survival.xaxis.get_major_formatter()
    assert formatter._scientific and tuple(formatter._powerlimits) == (-3, 4)


def test_the_sensitivity_figure_says_what_its_errors_are_of_and_the_largest_rejecting_step(tmp_path, monkeypatch):
    from matplotlib.colors import to_hex

    from cosim.studies import sensitivity

    shown = []
    monkeypatch.setattr(sensitivity, "save_figure", lambda figure, path: shown.append(figure) or path)
    rows = [{"step_size": h, "max_body_error_mm": e, "rms_body_error_mm": e / 2, "disturbance_rejected": h < 3e-3, "error": ""}
            for h, e in ((1e-3, 0.5), (2e-3, 1.0), (4e-3, 2.0))]
    study = {"scenario": "drop", "controller": "predictive", "coupling": "gauss-seidel", "rows": rows, "order_rms": 1.0,
             "order_max": 1.0, "order_caveat": None, "largest_rejecting_step": 2e-3, "sampled_reference": True,
             "criterion": "claim 3"}
    sensitivity.write_sensitivity(study, tmp_path)
    (text,) = shown[0].axes[0].texts
    assert text.get_text() == "reference sampled at each step: errors of the chain alone\nlargest step that still rejects: 2 ms"
    box = text.get_bbox_patch()
    assert box is not None and to_hex(box.get_facecolor()) == "#ffffff" and text.get_fontsize() == 9
    assert shown[0].axes[0].title.get_fontsize() == 10


@pytest.mark.filterwarnings("ignore:No artists with labels found")  # matplotlib's, of the figure's empty legend
def test_an_empty_grid_writes_an_empty_table(tmp_path):
    from cosim.studies.grid import write_grid

    table, figure = write_grid({"rows": [], "keys": ["plant.body_mass"]}, tmp_path)
    assert table.read_text() == "\n" and figure.exists()


def test_a_step_size_study_judges_the_drop_against_the_passive_hopper_of_its_own_ground():
    """With a 1 cm drop the passive hopper deviates 20 mm, not the 97 mm of the default 5 cm:
    the force law's run (given here for a study of the passive law, whose reference is quick)
    beats it, and the same run 10 mm lower does not."""
    from cosim.analysis.cases import reference_case
    from cosim.analysis.reference import simulate_reference
    from cosim.studies.gains import SWEEP_OPTIONS
    from cosim.studies.sensitivity import sensitivity_study
    from cosim.studies.tasks import KEPT_COLUMNS, CosimOutcome

    case = reference_case("drop", "force", ["ground.drop_depth=0.01"])
    run = simulate_reference(case.plant, case.schedule, case.controller, 3 * case.nominal.period, SWEEP_OPTIONS)
    shifts = {1e-3: 0.0, 2e-3: -0.010}

    def answer(task):
        trajectory = {"time": run.time, **{n: run[n] for n in KEPT_COLUMNS if n in run.columns}}
        trajectory["plant.body_height"] = trajectory["plant.body_height"] + shifts[task.step_size]
        return CosimOutcome(task, wall_time=0.1, trajectory=trajectory)

    study = sensitivity_study("drop", "passive", [1e-3, 2e-3], RunsHere(answer), "gauss-seidel", ("ground.drop_depth=0.01",))
    assert [row["disturbance_rejected"] for row in study["rows"]] == [True, False]
