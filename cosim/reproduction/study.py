"""``hopper-cosim reproduce``: the thesis's runs through the FMUs and the reference, for the
thesis law and the predictive law side by side.

Writes into the output folder: figures 6.1 to 6.6 (and an undisturbed overview) as PNG, every
force controller overlaid; ``metrics.json`` (docs/physics.md section 6 per run and per hop, for the
co-simulation and the reference) and ``report.md`` (the claims of docs/physics.md section 5 with
criteria, numbers and verdicts per controller; co-simulation versus reference errors; the gain
sweeps behind the default gains; the reflected-inertia sweeps; the step-size sweep; the
predictive law's targets). Every file is written through a temporary name and renamed.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

from cosim.analysis.claims import evaluate_claims
from cosim.analysis.comparison import event_errors, trajectory_errors
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.physical import physical_warnings
from cosim.analysis.reference import ReferenceOptions
from cosim.analysis.resolution import REFERENCE_RESOLUTION
from cosim.engine.master import Master
from cosim.errors import SystemDescriptionError, did_you_mean
from cosim.files import write_atomically
from cosim.hopper.scenarios import DISTURBANCES
from cosim.hopper.systems import prepare_system
from cosim.reproduction.external import NOT_AVAILABLE, ExternalController
from cosim.reproduction.figures import render_figures
from cosim.reproduction.report import render_report
from cosim.reproduction.targets import evaluate_targets, largest_rejecting_step, physical_limits, step_point
from cosim.studies.executors import LocalExecutor, Progress
from cosim.studies.gains import (
    SWEEP_OPTIONS,
    ReferenceJob,
    best_point,
    gain_settings,
    inertia_settings,
    run_reference_job,
    sweep_jobs,
    sweep_points,
)

__all__ = ["reproduce", "check_controllers", "FORCE_BANDWIDTHS", "RETRACT_BANDWIDTHS", "INERTIAS", "FORCE_CONTROLLERS",
           "PREDICTIVE_FORCE_BANDWIDTHS", "PREDICTIVE_COM_BANDWIDTHS", "STEP_SIZES"]

SCENARIOS = DISTURBANCES
FORCE_BANDWIDTHS = (6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0, 30.0, 40.0)
RETRACT_BANDWIDTHS = (10.0, 20.0, 40.0)
INERTIAS = (0.03, 0.1, 0.3, 1.0)
# The force controllers a reproduction compares with the passive hopper, by default.
FORCE_CONTROLLERS = ("force", "predictive")
# The predictive law's sweep: its force-loop and CoM-loop bandwidths [Hz].
PREDICTIVE_FORCE_BANDWIDTHS = (20.0, 40.0, 80.0)
PREDICTIVE_COM_BANDWIDTHS = (1.5, 2.5, 4.0)
# Communication steps of the step-size sweep of each force controller [s] (4 ms is a target's).
STEP_SIZES = (0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3, 16e-3)
TARGET_STEP = 4e-3
REFERENCE_OPTIONS = ReferenceOptions(rtol=1e-9, atol=1e-11)


def _event_errors(cosim_metrics, reference_metrics) -> dict:
    """The report's event errors (touchdown, liftoff, hop counts) of one run."""
    errors = event_errors(cosim_metrics, reference_metrics)
    del errors["max_peak_force_error_N"]
    return errors


def _clean(value):
    """JSON-safe: NaN and infinities become None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def check_controllers(controllers) -> tuple[str, ...]:
    """``--controller`` names of force controllers, each once, in order.

    Raises
    ------
    SystemDescriptionError
        For a name that is not a force controller (with the nearest one), or none at all.
    """
    from cosim.system.controllers import CONTROLLERS as PRESETS

    chosen = tuple(dict.fromkeys(controllers))
    for name in chosen:
        if name not in PRESETS or name == "passive":
            known = [n for n in PRESETS if n != "passive"]
            raise SystemDescriptionError(f"--controller {name!r}: not a force controller{did_you_mean(name, known)}; "
                                         f"known: {', '.join(known)}")
    if not chosen:
        raise SystemDescriptionError("reproduce: at least one force controller is needed")
    return chosen


def _cosim_runs(controller: str, step_size: float, build_dir, nominal, limit, done=None, fmi_version: str = "2",
                external: ExternalController | None = None) -> dict:
    """``{scenario: (result, metrics)}`` of one controller through the FMUs (our Python FMUs in
    ``fmi_version``) at one step; ``done`` is called after each run. ``controller`` is one of ours,
    or the label of ``external``."""
    runs = {}
    for scenario in SCENARIOS:
        if external is not None and controller == external.label:
            system = external.system_for(scenario, step_size, fmi_version)
        else:
            system = prepare_system(scenario, controller, step_size=step_size, fmi_version=fmi_version)
        result = Master(system, build_dir=build_dir).run()
        runs[scenario] = (result, compute_metrics(result, nominal, limit))
        if done is not None:
            done()
    return runs


def _counter(progress: Progress | None, total: int):
    """A callable that reports one more of ``total`` runs done to ``progress`` each call."""
    count = [0]

    def one_more() -> None:
        count[0] += 1
        if progress is not None:
            progress(count[0], total, None)

    return one_more


def _job_cost(job: ReferenceJob) -> int:
    """How long a reference run takes, as a rank: the predictive law's (sampled and held every
    step, about 0.5 s) over the thesis law's (0.1 s) over the passive hopper's; the tighter
    tolerance of the main runs over the sweeps'. For ordering only."""
    return 10 * {"predictive": 2, "force": 1}.get(job.controller, 0) + (job.options.rtol < SWEEP_OPTIONS.rtol)


def _sweep_plans(sweep: bool, full_sweep: bool, thesis, predictive, force_hz: float, retract_hz: float,
                 predictive_defaults, sweep_options) -> dict:
    """The reference sweeps of a reproduction: ``{key: (settings, controller, options)}``."""
    plans = {}
    if sweep and thesis:
        plans["gains"] = (gain_settings(list(FORCE_BANDWIDTHS), list(RETRACT_BANDWIDTHS)), "force", SWEEP_OPTIONS)
        plans["inertias"] = (inertia_settings(list(INERTIAS), force_hz, retract_hz), "force", SWEEP_OPTIONS)
        for inertia in INERTIAS if full_sweep else ():
            if inertia != 1.0:
                plans["best", inertia] = (gain_settings(list(FORCE_BANDWIDTHS), [retract_hz], inertia), "force", SWEEP_OPTIONS)
    if sweep and predictive:
        plans["predictive gains"] = (gain_settings(list(PREDICTIVE_FORCE_BANDWIDTHS), list(PREDICTIVE_COM_BANDWIDTHS)),
                                     "predictive", sweep_options)
        plans["predictive inertias"] = (inertia_settings(list(INERTIAS), predictive_defaults.force_bandwidth,
                                                         predictive_defaults.com_bandwidth), "predictive", sweep_options)
    return plans


def _claims(controllers, mine, cosim, cosim_metrics, reference, reference_metrics, nominal) -> dict:
    """The thesis's claims judged for each of our force controllers, on the reference and on the
    co-simulation, and for the user's (``mine``) on the co-simulation only."""
    amplitude = nominal.initial_body_height - nominal.minimum_body_height
    peak_energy = 0.5 * nominal.peak_force**2 / nominal.spring_stiffness
    claims = {}
    for name in controllers:
        claims[name] = {
            "reference": evaluate_claims({k: (reference[k], reference_metrics[k]) for k in reference}, nominal.peak_force,
                                         amplitude, peak_energy, nominal.initial_body_height, name, REFERENCE_RESOLUTION),
            "cosim": evaluate_claims({k: (cosim[k], cosim_metrics[k]) for k in cosim}, nominal.peak_force,
                                     amplitude, peak_energy, nominal.initial_body_height, name),
        }
    for name in mine:
        claims[name] = {"reference": None, "cosim": evaluate_claims({k: (cosim[k], cosim_metrics[k]) for k in cosim},
                                                                    nominal.peak_force, amplitude, peak_energy,
                                                                    nominal.initial_body_height, name)}
    return claims


def _sweep_sections(sweep_data, predictive_sweeps) -> dict:
    """The gain and inertia sweeps' sections of ``metrics.json`` (none when not run)."""
    sections = {}
    if sweep_data:
        points, best, inertias, inertia_best = sweep_data
        sections["gain_sweep"] = {
            "criterion": "minimise max(drop, soft) of max|y - y*| relative to the passive hopper; ties: least positive motor work",
            "points": [_point_dict(p) for p in points],
            "best": _point_dict(best),
        }
        sections["inertia_sweep"] = {
            "at_default_bandwidths": [_point_dict(p) for p in inertias],
            "best_per_inertia": [_point_dict(top) for _, top in inertia_best] or None,
        }
    if predictive_sweeps:
        points, best, inertias = predictive_sweeps
        sections["predictive_sweeps"] = {"points": [_point_dict(p) for p in points], "best": _point_dict(best),
                                         "inertias": [_point_dict(p) for p in inertias]}
    return sections


def reproduce(out_dir: Path, step_size: float = 1e-3, build_dir: Path | None = None, processes: int | None = None,
              sweep: bool = True, full_sweep: bool = False, log=print, progress: Progress | None = None,
              controllers=FORCE_CONTROLLERS, stage_progress=None, targets_file: Path | None = None,
              fmi_version: str = "2", external: ExternalController | None = None) -> dict:
    """Run the reproduction and write its files; returns the data of ``metrics.json``.

    ``controllers`` are the ``--controller`` names of the force controllers compared with the
    passive hopper (default: the thesis law and the predictive law). ``log`` gets a line at the
    end of each stage, with the time since the start; ``progress`` (an executor's progress
    callback) follows the reference sweeps' runs; ``stage_progress``, given a stage's name
    (``co-simulation``, ``reference``), returns such a callback for that stage's runs.
    ``targets_file`` is the ``targets.json`` of ``robustness-targets`` the report shows (default:
    the one shipped, :data:`cosim.reproduction.robustness_targets.SHIPPED_TARGETS`).
    ``fmi_version`` ("2" or "3", ``--fmi-version``) is the FMI version of the Python FMUs the
    co-simulation runs go through; the numbers are the same either way. ``external``
    (:func:`cosim.reproduction.external.external_controller`) is a controller of the user's,
    judged beside ours through the FMUs: its claims, runs, figures and step sweep, and
    :data:`~cosim.reproduction.external.NOT_AVAILABLE` where our monolithic reference is needed.
    """
    from controller import ForceControllerParameters, PredictiveControllerParameters, bandwidth_of_gains
    from cosim.system.controllers import CONTROLLERS as PRESETS

    controllers = check_controllers(controllers)
    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    defaults = ForceControllerParameters()
    predictive_defaults = PredictiveControllerParameters()
    force_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.force_kp)
    retract_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.retract_kp)
    names = ("passive", *controllers)
    # The user's controller runs through the FMUs only: the reference knows our laws alone.
    mine = (external.label,) if external is not None else ()
    kinds = {name: PRESETS[name].reference for name in names}
    thesis = next((c for c in controllers if kinds[c] == "force"), None)
    predictive = next((c for c in controllers if kinds[c] == "predictive"), None)
    options = replace(REFERENCE_OPTIONS, controller_period=step_size)
    sweep_options = replace(SWEEP_OPTIONS, controller_period=step_size)
    kinds_run = tuple(dict.fromkeys(kinds.values()))
    jobs = [ReferenceJob(s, kind, options=options) for s in SCENARIOS for kind in kinds_run]
    nominal = defaults.nominal()
    limit = defaults.motor_torque_limit
    plans = _sweep_plans(sweep, full_sweep, thesis, predictive, force_hz, retract_hz, predictive_defaults, sweep_options)
    plan_jobs = {key: sweep_jobs(settings, controller, plan_options) for key, (settings, controller, plan_options) in plans.items()}
    # Every distinct reference run once (the sweeps share their passive runs, and each inertia
    # sweep's point at 1 kg.m2 is a point of its gain grid when the bandwidths are the same), all
    # submitted now so that the two workers are never idle between stages. The longest first:
    # the runs the figures need, then the predictive law's (sampled every step), then the rest.
    sweep_runs = sorted(dict.fromkeys(job for found in plan_jobs.values() for job in found), key=_job_cost, reverse=True)
    pool = LocalExecutor(None, processes)
    step_sweeps: dict[str, list] = {}
    try:
        pending = {job: pool.submit(run_reference_job, job) for job in sorted(jobs, key=_job_cost, reverse=True)}
        pending_sweeps = {job: pool.submit(run_reference_job, job) for job in sweep_runs}
        # The co-simulation runs here while the workers run the reference.
        steps = STEP_SIZES if sweep else (TARGET_STEP,) if predictive else ()
        swept = (*controllers, *mine) if sweep else (predictive,) if predictive else ()
        one_more = _counter(stage_progress("co-simulation") if stage_progress else None,
                            3 * len(names + mine) + 3 * len(swept) * sum(h != step_size for h in steps))
        by_controller = {name: _cosim_runs(name, step_size, build_dir, nominal, limit, one_more, fmi_version, external)
                         for name in names + mine}
        log(f"co-simulation: {3 * len(names + mine)} runs at h = {step_size:g} s (done at {time.perf_counter() - started:.1f} s)")
        for name in swept:
            step_sweeps[name] = [(h, by_controller[name] if h == step_size else
                                  _cosim_runs(name, h, build_dir, nominal, limit, one_more, fmi_version, external))
                                 for h in steps]
        if step_sweeps:
            log(f"step sizes: {sum(len(v) for v in step_sweeps.values())} x 3 runs (done at {time.perf_counter() - started:.1f} s)")
        one_more = _counter(stage_progress("reference") if stage_progress else None, len(jobs))
        outcomes = []
        for job in jobs:
            outcomes.append(pending[job].result())
            one_more()
        log(f"reference: {len(jobs)} runs (done at {time.perf_counter() - started:.1f} s)")
        reference_by_kind = {(job.scenario, job.controller): outcome for job, outcome in zip(jobs, outcomes)}
        cosim = {(s, name): by_controller[name][s][0] for name in names + mine for s in SCENARIOS}
        reference = {(s, name): reference_by_kind[s, kinds[name]][0] for name in names for s in SCENARIOS}
        # Drawn while the sweeps run; written with the other files at the end.
        figures = render_figures({**{(s, c, "cosim"): r for (s, c), r in cosim.items()},
                                  **{(s, c, "reference"): r for (s, c), r in reference.items()}}, nominal, step_size,
                                 controllers + mine)
        pool.progress = progress
        done = dict(zip(pending_sweeps, pool.gather(list(pending_sweeps.values()))))
    except BaseException:
        pool.close(cancel=True)  # Ctrl-C, a failure: stop the workers now, their runs are not needed
        raise
    pool.close()
    points = {key: sweep_points(plans[key][0], [done[job] for job in found], plans[key][1]) for key, found in plan_jobs.items()}
    sweep_data = predictive_sweeps = None
    if "gains" in points:
        best = best_point(points["gains"])
        inertia_best = [(inertia, best if inertia == 1.0 else best_point(points["best", inertia])) for inertia in INERTIAS if full_sweep]
        sweep_data = (points["gains"], best, points["inertias"], inertia_best)
        log(f"sweeps, thesis law: {len(points['gains'])} gain settings, {len(INERTIAS)} inertias "
            f"(done at {time.perf_counter() - started:.1f} s)")
    if "predictive gains" in points:
        predictive_sweeps = (points["predictive gains"], best_point(points["predictive gains"]), points["predictive inertias"])
        log(f"sweeps, predictive law: {len(points['predictive gains'])} settings, {len(INERTIAS)} inertias "
            f"(done at {time.perf_counter() - started:.1f} s)")
    cosim_metrics = {(s, name): by_controller[name][s][1] for name in names + mine for s in SCENARIOS}
    reference_metrics = {(s, name): reference_by_kind[s, kinds[name]][1] for name in names for s in SCENARIOS}

    claims = _claims(controllers, mine, cosim, cosim_metrics, reference, reference_metrics, nominal)

    comparison = {
        f"{s}/{c}": {**trajectory_errors(cosim[s, c], reference[s, c]), **_event_errors(cosim_metrics[s, c], reference_metrics[s, c])}
        for s in SCENARIOS for c in names
    }
    data = {
        "settings": {
            "step_size": step_size, "coupling": "gauss-seidel", "controllers": list(controllers), "fmi_version": fmi_version,
            "reference": {"method": "Radau", "rtol": REFERENCE_OPTIONS.rtol, "atol": REFERENCE_OPTIONS.atol},
            "gains": {"force_kp": defaults.force_kp, "force_kd": defaults.force_kd, "retract_kp": defaults.retract_kp,
                      "retract_kd": defaults.retract_kd, "force_bandwidth_hz": force_hz, "retract_bandwidth_hz": retract_hz},
            "predictive": asdict(predictive_defaults),
            "nominal": {"fall_time": nominal.fall_time, "stance_duration": nominal.stance_duration,
                        "period": nominal.period, "peak_force": nominal.peak_force},
        },
        "runs": {
            **{f"{s}/{c}": {"cosim": cosim_metrics[s, c].as_dict(), "reference": reference_metrics[s, c].as_dict()}
               for s in SCENARIOS for c in names},
            **{f"{s}/{c}": {"cosim": cosim_metrics[s, c].as_dict()} for s in SCENARIOS for c in mine},
        },
        "cosim_vs_reference": comparison,
        "physical_warnings": {
            f"{s}/{c}": {"cosim": physical_warnings(cosim[s, c]) + list(cosim[s, c].metadata.get("warnings", [])),
                         **({"reference": physical_warnings(reference[s, c])} if c in names else {})}
            for s in SCENARIOS for c in names + mine
        },
        "claims": {name: {source: NOT_AVAILABLE if found is None else [asdict(c) for c in found] for source, found in sources.items()}
                   for name, sources in claims.items()},
    }
    if external is not None:
        data["settings"]["external"] = external.as_dict()
    data.update(_sweep_sections(sweep_data, predictive_sweeps))
    step_points = {}
    for name, runs_by_step in step_sweeps.items():
        passive = by_controller["passive"]
        step_points[name] = [step_point(h, runs, passive) for h, runs in runs_by_step]
    if sweep and step_points:
        data["step_sweep"] = {name: {"points": [p.as_dict() for p in found], "largest_rejecting_step": largest_rejecting_step(found)}
                              for name, found in step_points.items()}
    targets = limits = None
    if predictive and thesis:
        at_target = dict(step_sweeps[predictive])[TARGET_STEP]
        targets = evaluate_targets({"new_1ms": by_controller[predictive], "new_4ms": at_target, "thesis_1ms": by_controller[thesis]},
                                   cosim["undisturbed", "passive"], nominal.peak_force, nominal.initial_body_height, limit)
        limits = physical_limits(cosim["drop", predictive], cosim_metrics["drop", predictive], nominal, predictive_defaults)
        data["targets"] = {"controller": predictive, "compared_with": thesis, "step_size": step_size, "target_step": TARGET_STEP,
                           "rows": [asdict(t) for t in targets], "physical_limits": limits}
    robustness = _robustness_targets(data, step_size, targets_file, build_dir)
    log(f"row 1 of the robustness targets re-measured ({time.perf_counter() - started:.1f} s)")
    figures = [write_atomically(out_dir / name, png) for name, png in figures.items()]
    write_atomically(out_dir / "metrics.json", json.dumps(_clean(data), indent=1))
    elapsed = time.perf_counter() - started
    write_atomically(out_dir / "report.md", render_report(data, claims, sweep_data, predictive_sweeps, step_points, targets, figures, elapsed,
                                                         robustness))
    log(f"wrote {len(figures)} figures, metrics.json and report.md to {out_dir} (done at {time.perf_counter() - started:.1f} s)")
    return data


def _robustness_targets(data: dict, step_size: float, targets_file: Path | None, build_dir: Path | None) -> list[str]:
    """The report's robustness section; row 1 measured again goes into ``data``."""
    from cosim.reproduction.robustness_targets import SHIPPED_TARGETS, load_targets, nominal_row, targets_section
    from cosim.system.controllers import law_name

    targets = load_targets(targets_file)
    laws = list(targets["controllers"]) if targets else ["force", "adaptive"]
    live = nominal_row(laws, step_size, build_dir)
    source = str(targets_file) if targets_file is not None else f"the table shipped with the project ({SHIPPED_TARGETS.name})"
    data["robustness_targets"] = {"source": source, "row_1_now": live}
    return targets_section(targets, source, live, {name: law_name(name) for name in laws})


def _point_dict(point) -> dict:
    return {
        "force_hz": point.force_hz, "retract_hz": point.retract_hz, "reflected_inertia": point.reflected_inertia,
        "drop_max_body_error_mm": point.drop.max_body_error_mm, "soft_max_body_error_mm": point.soft.max_body_error_mm,
        "drop_ratio": point.drop_ratio, "soft_ratio": point.soft_ratio, "score": point.score,
        "motor_positive_work": point.motor_work,
        "drop_rms_force_error": point.drop.rms_force_error, "soft_rms_force_error": point.soft.rms_force_error,
        "drop_last_apex_shift_ms": point.drop.last_apex_phase_shift_ms, "soft_last_apex_shift_ms": point.soft.last_apex_phase_shift_ms,
        "claims": point.claims,
    }
