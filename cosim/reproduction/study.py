"""``hopper-cosim reproduce``: the thesis's six runs through the FMUs and the reference.

Writes into the output folder: figures 6.1 to 6.6 (and an undisturbed overview) as PNG,
``metrics.json`` (MODEL.md section 6 per run and per hop, for the co-simulation and the
reference) and ``report.md`` (the claims of MODEL.md section 5 with criteria, numbers and
verdicts; co-simulation versus reference errors; the gain sweep behind the default gains; the
reflected-inertia sweep). Every file is written through a temporary name and renamed.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

from cosim.analysis.cases import CONTROLLERS
from cosim.analysis.claims import evaluate_claims
from cosim.analysis.comparison import event_errors, trajectory_errors
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.physical import physical_warnings
from cosim.analysis.reference import ReferenceOptions
from cosim.engine.master import Master
from cosim.files import write_atomically
from cosim.reproduction.figures import write_figures
from cosim.reproduction.report import render_report
from cosim.studies.executors import LocalExecutor, Progress
from cosim.studies.gains import ReferenceJob, gain_sweep, inertia_sweep, run_reference_job
from cosim.system.presets import DISTURBANCES, prepare_system

__all__ = ["reproduce", "FORCE_BANDWIDTHS", "RETRACT_BANDWIDTHS", "INERTIAS"]

SCENARIOS = DISTURBANCES
FORCE_BANDWIDTHS = (6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0, 30.0, 40.0)
RETRACT_BANDWIDTHS = (10.0, 20.0, 40.0)
INERTIAS = (0.03, 0.1, 0.3, 1.0)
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


def reproduce(out_dir: Path, step_size: float = 1e-3, build_dir: Path | None = None, processes: int | None = None,
              sweep: bool = True, full_sweep: bool = False, log=print, progress: Progress | None = None) -> dict:
    """Run the reproduction and write its files; returns the data of ``metrics.json``.

    ``log`` gets a line at the end of each stage; ``progress`` (an executor's progress
    callback) follows the runs of the gain and inertia sweeps.
    """
    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    # Reference runs and sweeps go to worker processes while the FMUs run here.
    from controller import ForceControllerParameters, bandwidth_of_gains

    defaults = ForceControllerParameters()
    force_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.force_kp)
    retract_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.retract_kp)
    jobs = [ReferenceJob(s, c, options=REFERENCE_OPTIONS) for s in SCENARIOS for c in CONTROLLERS]
    pool = LocalExecutor(None, processes)
    pool.progress = progress
    sweep_data = None
    try:
        pending = [pool.submit(run_reference_job, job) for job in jobs]
        cosim, cosim_metrics = {}, {}
        for scenario in SCENARIOS:
            for controller in CONTROLLERS:
                system = prepare_system(scenario, controller, step_size=step_size)
                cosim[scenario, controller] = Master(system, build_dir=build_dir).run()
        log(f"co-simulation: 6 runs at h = {step_size:g} s ({time.perf_counter() - started:.1f} s)")
        outcomes = [f.result() for f in pending]
        log(f"reference: 6 runs ({time.perf_counter() - started:.1f} s)")
        if sweep:
            points, best = gain_sweep(list(FORCE_BANDWIDTHS), list(RETRACT_BANDWIDTHS), executor=pool)
            inertias = inertia_sweep(list(INERTIAS), force_hz, retract_hz, executor=pool)
            inertia_best = []
            for inertia in INERTIAS if full_sweep else ():
                top = best if inertia == 1.0 else gain_sweep(list(FORCE_BANDWIDTHS), [retract_hz], inertia, pool)[1]
                inertia_best.append((inertia, top))
            sweep_data = (points, best, inertias, inertia_best)
            log(f"sweeps: {len(points)} gain settings, {len(INERTIAS)} inertias ({time.perf_counter() - started:.1f} s)")
    finally:
        pool.close()
    reference, reference_metrics = {}, {}
    for job, (result, metrics, _, _) in zip(jobs, outcomes):
        reference[job.scenario, job.controller] = result
        reference_metrics[job.scenario, job.controller] = metrics
    gains = defaults
    nominal = gains.nominal()
    for key, result in cosim.items():
        cosim_metrics[key] = compute_metrics(result, nominal, gains.motor_torque_limit)

    amplitude = nominal.initial_body_height - nominal.minimum_body_height
    peak_energy = 0.5 * nominal.peak_force**2 / nominal.spring_stiffness
    claims_reference = evaluate_claims({k: (reference[k], reference_metrics[k]) for k in reference},
                                       nominal.peak_force, amplitude, peak_energy, nominal.initial_body_height)
    claims_cosim = evaluate_claims({k: (cosim[k], cosim_metrics[k]) for k in cosim},
                                   nominal.peak_force, amplitude, peak_energy, nominal.initial_body_height)

    figures = write_figures(out_dir, {**{(s, c, "cosim"): r for (s, c), r in cosim.items()},
                                      **{(s, c, "reference"): r for (s, c), r in reference.items()}}, nominal, step_size)
    comparison = {
        f"{s}/{c}": {**trajectory_errors(cosim[s, c], reference[s, c]), **_event_errors(cosim_metrics[s, c], reference_metrics[s, c])}
        for s in SCENARIOS for c in CONTROLLERS
    }
    data = {
        "settings": {
            "step_size": step_size, "coupling": "gauss-seidel",
            "reference": {"method": "Radau", "rtol": REFERENCE_OPTIONS.rtol, "atol": REFERENCE_OPTIONS.atol},
            "gains": {"force_kp": gains.force_kp, "force_kd": gains.force_kd, "retract_kp": gains.retract_kp,
                      "retract_kd": gains.retract_kd, "force_bandwidth_hz": force_hz, "retract_bandwidth_hz": retract_hz},
            "nominal": {"fall_time": nominal.fall_time, "stance_duration": nominal.stance_duration,
                        "period": nominal.period, "peak_force": nominal.peak_force},
        },
        "runs": {
            f"{s}/{c}": {"cosim": cosim_metrics[s, c].as_dict(), "reference": reference_metrics[s, c].as_dict()}
            for s in SCENARIOS for c in CONTROLLERS
        },
        "cosim_vs_reference": comparison,
        "physical_warnings": {
            f"{s}/{c}": {"cosim": physical_warnings(cosim[s, c]) + list(cosim[s, c].metadata.get("warnings", [])),
                         "reference": physical_warnings(reference[s, c])}
            for s in SCENARIOS for c in CONTROLLERS
        },
        "claims": {"reference": [asdict(c) for c in claims_reference], "cosim": [asdict(c) for c in claims_cosim]},
    }
    if sweep_data:
        points, best, inertias, inertia_best = sweep_data
        data["gain_sweep"] = {
            "criterion": "minimise max(drop, soft) of max|y - y*| relative to the passive hopper; ties: least positive motor work",
            "points": [_point_dict(p) for p in points],
            "best": _point_dict(best),
        }
        data["inertia_sweep"] = {
            "at_default_bandwidths": [_point_dict(p) for p in inertias],
            "best_per_inertia": [_point_dict(top) for _, top in inertia_best] or None,
        }
    write_atomically(out_dir / "metrics.json", json.dumps(_clean(data), indent=1))
    elapsed = time.perf_counter() - started
    write_atomically(out_dir / "report.md", render_report(data, claims_reference, claims_cosim, sweep_data, figures, elapsed))
    log(f"wrote {len(figures)} figures, metrics.json and report.md to {out_dir} ({time.perf_counter() - started:.1f} s)")
    return data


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
