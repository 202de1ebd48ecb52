"""``report.md`` of the reproduction: the claims with criteria, numbers and verdicts, the
co-simulation versus reference errors, and the sweeps, as Markdown from ``metrics.json``'s data."""

from __future__ import annotations

import math
from pathlib import Path

from cosim.analysis.claims import Claim

__all__ = ["render_report"]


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


def render_report(data, claims_reference: list[Claim], claims_cosim: list[Claim], sweep_data, figures, elapsed) -> str:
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
