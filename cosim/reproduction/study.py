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


from cosim.analysis.claims import Claim, evaluate_claims
from cosim.analysis.comparison import event_errors, trajectory_errors
from cosim.reproduction.figures import write_figures
from cosim.engine.master import Master
from cosim.analysis.metrics import compute_metrics
from cosim.analysis.physical import physical_warnings
from cosim.analysis.reference import ReferenceOptions
from cosim.files import write_atomically
from cosim.analysis.cases import CONTROLLERS
from cosim.system.presets import DISTURBANCES, prepare_system
from cosim.studies.gains import ReferenceJob, gain_sweep, inertia_sweep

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
              sweep: bool = True, full_sweep: bool = False, log=print) -> dict:
    """Run the reproduction and write its files; returns the data of ``metrics.json``."""
    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    # Reference runs and sweeps go to worker processes while the FMUs run here.
    from concurrent.futures import ProcessPoolExecutor

    from controller import ForceControllerParameters, bandwidth_of_gains

    from cosim.studies.gains import default_processes, run_reference_job

    defaults = ForceControllerParameters()
    force_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.force_kp)
    retract_hz = bandwidth_of_gains(defaults.rotor_inertia, defaults.retract_kp)
    jobs = [ReferenceJob(s, c, options=REFERENCE_OPTIONS) for s in SCENARIOS for c in CONTROLLERS]
    workers = processes if processes is not None else default_processes()
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    sweep_data = None
    try:
        pending = [pool.submit(run_reference_job, job) for job in jobs] if pool else None
        cosim, cosim_metrics = {}, {}
        for scenario in SCENARIOS:
            for controller in CONTROLLERS:
                system = prepare_system(scenario, controller, step_size=step_size)
                cosim[scenario, controller] = Master(system, build_dir=build_dir).run()
        log(f"co-simulation: 6 runs at h = {step_size:g} s ({time.perf_counter() - started:.1f} s)")
        outcomes = [f.result() for f in pending] if pool else [run_reference_job(job) for job in jobs]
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
        if pool is not None:
            pool.shutdown()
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
            f"{s}/{c}": {"cosim": physical_warnings(cosim[s, c])
                         + [w for w in cosim[s, c].metadata.get("warnings", []) if "is not connected" not in w],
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
    write_atomically(out_dir / "report.md", _report(data, claims_reference, claims_cosim, sweep_data, figures, elapsed))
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


def _claim_list(claims: dict) -> str:
    held = [name for name, holds in claims.items() if holds]
    return ", ".join(held) if held else "none"


def _all_claims_sentence(points, what: str) -> str:
    """Whether any point makes every gain-dependent claim hold, and which claims hold nowhere."""
    if not points:
        return ""
    names = list(points[0].claims)
    everywhere_false = [n for n in names if not any(p.claims[n] for p in points)]
    full = [p for p in points if all(p.claims.values())]
    if full:
        where = ", ".join(f"{p.force_hz:g}/{p.retract_hz:g} Hz at I = {p.reflected_inertia:g}" for p in full)
        return f"Every claim (with 1, 2 and 4, which do not depend on the gains) holds at: {where}."
    text = f"**No {what} of this sweep makes every claim hold.**"
    if everywhere_false:
        text += f" Claim{'s' if len(everywhere_false) > 1 else ''} {', '.join(everywhere_false)} hold{'s' if len(everywhere_false) == 1 else ''} at none of them."
    return text


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell (the criteria use |x| for magnitudes)."""
    return str(text).replace("|", "\\|")


def _verdict(holds: bool) -> str:
    return "reproduced" if holds else "**not reproduced**"


def _report(data, claims_reference: list[Claim], claims_cosim: list[Claim], sweep_data, figures, elapsed) -> str:
    s = data["settings"]
    g = s["gains"]
    lines = [
        "# Reproduction of Koepl (2009), chapter 6",
        "",
        f"Six runs (undisturbed, drop, soft x passive, force-controlled) through the FMUs (Gauss-Seidel, "
        f"h = {s['step_size']:g} s) and through the monolithic reference (Radau, rtol {s['reference']['rtol']:g}). "
        f"Force controller: {g['force_bandwidth_hz']:.3g} Hz force loop (Kp = {g['force_kp']:.4g} N.m/rad, "
        f"Kd = {g['force_kd']:.4g} N.m.s/rad), {g['retract_bandwidth_hz']:.3g} Hz retract loop "
        f"(Kp = {g['retract_kp']:.4g}, Kd = {g['retract_kd']:.4g}), critically damped on the rotor inertia.",
        "",
        "## The thesis's claims",
        "",
        "Verdicts on the reference (the continuous system the thesis simulated) and on the co-simulation.",
        "",
        "| # | claim | criterion | measured (reference) | reference | co-simulation |",
        "|---|---|---|---|---|---|",
    ]
    for ref, co in zip(claims_reference, claims_cosim):
        lines.append(f"| {ref.number} | {_cell(ref.text)} | {_cell(ref.criterion)} | {_cell(ref.measured)} | "
                     f"{_verdict(ref.holds)} | {_verdict(co.holds)} |")
    failing = [c.number for c in claims_reference if not c.holds]
    lines += ["", ("Every claim holds in the reference at these gains." if not failing else
                   f"Not reproduced in the reference at these gains: {', '.join(failing)}. The numbers are in the table; "
                   "the sweeps below show how the outcome depends on the gains and the reflected inertia.")]
    lines += ["", "## Runs", "", "| run | source | peak force per hop [N] | stance per hop [s] | apex lag per hop [ms] | "
              "max / RMS CoM error [mm] | RMS force error [N] | motor work +/- [J] | spring share |", "|---|---|---|---|---|---|---|---|---|"]
    for name, sources in data["runs"].items():
        for source, m in sources.items():
            hops = m["hops"]
            peaks = " ".join(f"{h['peak_force']:.1f}" for h in hops)
            stances = " ".join(f"{h['stance_duration']:.4f}" for h in hops if math.isfinite(h["stance_duration"]))
            lags = " ".join(f"{1e3 * h['apex_lag']:.2f}" for h in hops if math.isfinite(h["apex_lag"]))
            lines.append(
                f"| {name} | {source} | {peaks} | {stances} | {lags} | {m['max_body_error_mm']:.2f} / {m['rms_body_error_mm']:.2f} | "
                f"{m['rms_force_error']:.1f} | {m['motor_positive_work']:.2f} / {m['motor_negative_work']:.2f} | "
                f"{m['spring_work_share']:.2f} |"
            )
    lines += ["", "## Co-simulation versus the monolithic reference", "",
              f"Errors of the FMU co-simulation at h = {s['step_size']:g} s against the reference, on the co-simulation's grid. "
              "The passive runs are exact (the plant is exact for held inputs and a locked motor needs none); the force-controlled "
              "runs carry the coupling error of a controller sampled and held at the communication step.", "",
              "| run | max / RMS CoM error [mm] | RMS toe-force error [N] | max touchdown / liftoff time error [ms] |", "|---|---|---|---|"]
    for name, c in data["cosim_vs_reference"].items():
        lines.append(f"| {name} | {c['max_body_error_mm']:.4g} / {c['rms_body_error_mm']:.4g} | {c['rms_force_error_N']:.4g} | "
                     f"{c['max_touchdown_time_error_ms']:.3g} / {c['max_liftoff_time_error_ms']:.3g} |")
    lines += ["", "## Physically invalid states", "",
              "Spring bottoming, actuator out of travel (below zero or beyond actuator_max_length) and body below the ground, "
              "and any FMU warning, per run:", ""]
    found = False
    for name, sources in data["physical_warnings"].items():
        for source, messages in sources.items():
            for message in messages:
                found = True
                lines.append(f"- {name} ({source}): {message}")
    if not found:
        lines.append("None in any run.")
    if sweep_data:
        points, best, inertias, inertia_best = sweep_data
        lines += ["", "## Default gains: the sweep", "",
                  "Critically damped gains (Kp = J w^2, Kd = 2 J w on the rotor inertia J = I/G^2) over force-loop and retract-loop "
                  "bandwidths, each point run on the drop and the soft scenario in the reference. **Criterion:** minimise the worse "
                  "of the two relative CoM deviations, max(drop, soft) of max|y - y*| divided by the passive hopper's; ties go to the "
                  "least positive motor work.", "",
                  "| force [Hz] | retract [Hz] | drop max CoM error [mm] (x passive) | soft max CoM error [mm] (x passive) | score | "
                  "motor work + [J] | claims that hold (of 3, 5, 6, 7a, 7b) |",
                  "|---|---|---|---|---|---|---|"]
        for p in points:
            mark = " **best**" if p is best else ""
            lines.append(f"| {p.force_hz:g} | {p.retract_hz:g} | {p.drop.max_body_error_mm:.1f} ({p.drop_ratio:.2f}) | "
                         f"{p.soft.max_body_error_mm:.1f} ({p.soft_ratio:.2f}) | {p.score:.3f}{mark} | {p.motor_work:.1f} | "
                         f"{_claim_list(p.claims)} |")
        chosen = (abs(best.force_hz - g["force_bandwidth_hz"]) < 1e-6 and abs(best.retract_hz - g["retract_bandwidth_hz"]) < 1e-6)
        lines += ["", _all_claims_sentence(points, "gain setting"),
                  "", f"Best: {best.force_hz:g} Hz force, {best.retract_hz:g} Hz retract (score {best.score:.3f}). "
                  + ("The defaults are this point." if chosen else
                     f"**The defaults ({g['force_bandwidth_hz']:.3g} / {g['retract_bandwidth_hz']:.3g} Hz) are not the sweep's best.**"),
                  "", "No single bandwidth is best for both disturbances: a stiff force loop tracks the soft ground's profile but "
                  "drives the leg hard into the lowered ground (saturated torque, overshoot at the delayed touchdown); a soft loop "
                  "lands gently after the drop but follows the soft ground's profile poorly.",
                  "", "## Reflected inertia", "",
                  f"The default bandwidths ({g['force_bandwidth_hz']:.3g} / {g['retract_bandwidth_hz']:.3g} Hz) with the gains "
                  "rescaled to each rotor inertia, so the loop dynamics stay the same and only the motor's mass changes"
                  + (", and the best force bandwidth of the grid for each inertia:" if inertia_best else ":"), "",
                  "| I [kg.m2] | drop max CoM error (x passive) | soft max CoM error (x passive) | drop / soft RMS force error [N] "
                  "| drop / soft time in saturation [ms] | claims that hold (of 3, 5, 6, 7a, 7b) |"
                  + (" best force bandwidth [Hz] | its score |" if inertia_best else ""),
                  "|---|---|---|---|---|---|" + ("---|---|" if inertia_best else "")]
        best_by_inertia = dict(inertia_best)
        for p in inertias:
            row = (f"| {p.reflected_inertia:g} | {p.drop.max_body_error_mm:.1f} mm ({p.drop_ratio:.2f}) | "
                   f"{p.soft.max_body_error_mm:.1f} mm ({p.soft_ratio:.2f}) | {p.drop.rms_force_error:.1f} / {p.soft.rms_force_error:.1f} | "
                   f"{1e3 * p.drop.time_in_saturation:.1f} / {1e3 * p.soft.time_in_saturation:.1f} | {_claim_list(p.claims)} |")
            if inertia_best:
                top = best_by_inertia[p.reflected_inertia]
                row += f" {top.force_hz:g} | {top.score:.3f} |"
            lines.append(row)
        lines += ["", _all_claims_sentence(inertias, "reflected inertia"),
                  "", "With the gains rescaled to J, the compensated motor loop J theta'' = Kp e + Kd e' does not depend on J "
                  "while the command stays inside the torque limit: inertias that never saturate give the same run, and a "
                  "large inertia differs only through saturation (the time in saturation says which). The CoM claims (3 and "
                  "5) hold wherever both ratios are below 1."]
    lines += ["", "## Figures", ""] + [f"- `{Path(f).name}`" for f in figures]
    lines += ["", f"Generated in {elapsed:.1f} s.", ""]
    return "\n".join(lines)
