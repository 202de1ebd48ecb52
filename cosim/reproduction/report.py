"""``report.md`` of the reproduction: the claims with criteria, numbers and verdicts, the
co-simulation versus reference errors, and the sweeps, as Markdown from ``metrics.json``'s data."""

from __future__ import annotations

import math
from pathlib import Path

from cosim.analysis.claims import verdict
from cosim.analysis.resolution import REFERENCE_RESOLUTION, at_resolution
from cosim.reproduction.external import NOT_AVAILABLE
from cosim.system.controllers import law_name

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


def _verdict(claim) -> str:
    said = verdict(claim.number, claim.holds)
    return said if claim.holds else f"**{said}**"


def _and(items: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


def _summary(judged: list, source: str = "the reference") -> str:
    """One line on the verdicts of ``source``: the claims not reproduced, the shortcomings not shown."""
    failing = [c.number for c in judged if not c.holds and not c.number.startswith("7")]
    absent = [c.number for c in judged if not c.holds and c.number.startswith("7")]
    said = [f"not reproduced in {source}: {', '.join(failing)}" if failing else f"every claim reproduced in {source}"]
    if absent:
        said.append(f"shortcoming{'s' if len(absent) > 1 else ''} not shown: {', '.join(absent)}")
    return "; ".join(said) + "."


def _claims_table(claims: dict) -> list[str]:
    """The claims, each controller's measured numbers and verdicts side by side; a controller
    without reference claims (the user's) shows its co-simulation's numbers and says why its
    reference column is empty."""
    names = list(claims)
    header = "| # | claim | criterion |" + "".join(
        f" measured ({law_name(n)}, {'reference' if claims[n]['reference'] is not None else 'co-simulation'}) | "
        f"{law_name(n)}: reference | {law_name(n)}: co-simulation |" for n in names)
    lines = [header, "|---|---|---|" + "---|---|---|" * len(names)]
    first = claims[names[0]]["reference"] or claims[names[0]]["cosim"]
    for i, claim in enumerate(first):
        row = f"| {claim.number} | {_cell(claim.text)} | {_cell(claim.criterion)} |"
        for name in names:
            ref, co = claims[name]["reference"], claims[name]["cosim"][i]
            if ref is None:
                row += f" {_cell(co.measured)} | {NOT_AVAILABLE} | {_verdict(co)} |"
            else:
                row += f" {_cell(ref[i].measured)} | {_verdict(ref[i])} | {_verdict(co)} |"
        lines.append(row)
    return lines


def _title(name: str, external: str | None) -> str:
    """A controller's name at the start of a sentence or heading: the user's as it is."""
    return name if name == external else law_name(name).capitalize()


def _run_rows(runs: dict) -> list[str]:
    """The rows of the runs table: per run and source, each hop's peak force, stance and apex
    lag, and the run's errors and work."""
    rows = []
    for name, sources in runs.items():
        for source, m in sources.items():
            hops = m["hops"]
            peaks = " ".join(f"{h['peak_force']:.1f}" for h in hops)
            stances = " ".join(f"{h['stance_duration']:.4f}" for h in hops if math.isfinite(h["stance_duration"]))
            lags = " ".join(f"{1e3 * h['apex_lag']:.2f}" for h in hops if math.isfinite(h["apex_lag"]))
            rows.append(
                f"| {name} | {source} | {peaks} | {stances} | {lags} | {m['max_body_error_mm']:.2f} / {m['rms_body_error_mm']:.2f} | "
                f"{m['rms_force_error']:.1f} | {m['motor_positive_work']:.2f} / {m['motor_negative_work']:.2f} | "
                f"{m['spring_work_share']:.2f} |"
            )
    return rows


def render_report(data, claims: dict, sweep_data, predictive_sweeps, step_points, targets, figures, elapsed,
                  robustness: list[str] = ()) -> str:
    s = data["settings"]
    g = s["gains"]
    names = list(claims)
    external = s.get("external", {}).get("label")
    lines = [
        "# Reproduction of Koepl (2009), chapter 6, and a predictive law beyond it",
        "",
        f"{_and(['The passive hopper'] + [f'your controller {n}' if n == external else 'the ' + law_name(n) for n in names])} "
        "in the undisturbed, drop and soft scenarios, through the "
        f"FMUs (Gauss-Seidel, h = {s['step_size']:g} s) and through the monolithic reference (Radau, rtol {s['reference']['rtol']:g}). "
        f"Thesis law: {g['force_bandwidth_hz']:.3g} Hz force loop (Kp = {g['force_kp']:.4g} N.m/rad, "
        f"Kd = {g['force_kd']:.4g} N.m.s/rad), {g['retract_bandwidth_hz']:.3g} Hz retract loop "
        f"(Kp = {g['retract_kp']:.4g}, Kd = {g['retract_kd']:.4g}), critically damped on the rotor inertia; the reference runs "
        "it as a continuous controller. "
        + (f"Predictive law: {s['predictive']['force_bandwidth']:g} Hz force loop, {s['predictive']['com_bandwidth']:g} Hz "
           f"centre-of-mass loop, plan capped at {s['predictive']['force_cap_ratio']:g} F*_pk; the reference runs it sampled and "
           f"held every {s['step_size']:g} s on its own plant (it is a sampled law), so its reference column checks the FMU chain, "
           "not the law." if "predictive" in names else ""),
        "",
        "## The thesis's claims",
        "",
        "Verdicts on the reference and on the co-simulation, for each force controller.",
        "",
    ]
    lines += _claims_table(claims)
    for name in names:
        if name == external:
            lines += ["", f"{name}: {_summary(claims[name]['cosim'], 'the co-simulation')} Its reference column is "
                      f"{NOT_AVAILABLE}: the monolithic reference integrates our laws, not a law inside an FMU."]
        else:
            lines += ["", f"{law_name(name).capitalize()}: {_summary(claims[name]['reference'])}"]
    lines += ["", "The sweeps below show how the outcome depends on the gains and the reflected inertia."]
    lines += ["", "## Runs", "", "| run | source | peak force per hop [N] | stance per hop [s] | apex lag per hop [ms] | "
              "max / RMS CoM error [mm] | RMS force error [N] | motor work +/- [J] | spring share |", "|---|---|---|---|---|---|---|---|---|"]
    lines += _run_rows(data["runs"])
    r = REFERENCE_RESOLUTION
    lines += ["", "## Co-simulation versus the monolithic reference", "",
              f"Errors of the FMU co-simulation at h = {s['step_size']:g} s against the reference, on the co-simulation's grid. "
              "The passive runs are exact (the plant is exact for held inputs and a locked motor needs none); the thesis law's "
              "runs carry the coupling error of a controller sampled and held at the communication step. The predictive law is "
              "sampled and held in its reference too, so its rows measure the FMU adapter, the master and the exact stepper "
              "against an independent plant solution. An error below what the reference resolves is printed as a bound "
              f"(< {r.length_mm:g} mm, < {r.force_n:g} N, < {r.time_ms:g} ms; docs/testing.md says why).", "",
              "| run | max / RMS CoM error [mm] | RMS toe-force error [N] | max touchdown / liftoff time error [ms] |", "|---|---|---|---|"]
    for name, c in data["cosim_vs_reference"].items():
        lines.append(f"| {name} | {at_resolution(c['max_body_error_mm'], r.length_mm, '.4g')} / "
                     f"{at_resolution(c['rms_body_error_mm'], r.length_mm, '.4g')} | {at_resolution(c['rms_force_error_N'], r.force_n, '.4g')} | "
                     f"{at_resolution(c['max_touchdown_time_error_ms'], r.time_ms)} / {at_resolution(c['max_liftoff_time_error_ms'], r.time_ms)} |")
    if external:
        lines += ["", f"{external}: {NOT_AVAILABLE}" + (" (the communication-step section below shows how its runs change with "
                                                          "the step)." if step_points else ".")]
    lines += ["", "## Physically invalid states", "",
              "Spring bottoming, actuator out of travel (below zero or beyond actuator_max_length) and body below the ground, "
              "and any FMU warning, per run:", ""]
    warned = [f"- {name} ({source}): {message}" for name, sources in data["physical_warnings"].items()
              for source, messages in sources.items() for message in messages]
    lines += warned or ["None in any run."]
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
    if targets:
        lines += _targets_section(data["targets"], targets)
    if predictive_sweeps:
        lines += _predictive_sweep_section(data, predictive_sweeps)
    if step_points:
        lines += _step_section(data, step_points, external)
    lines += list(robustness)
    lines += ["", "## Figures", ""] + [f"- `{Path(f).name}`" for f in figures]
    lines += ["", f"Generated in {elapsed:.1f} s.", ""]
    return "\n".join(lines)


def _number(value: float) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.3g}"


def _targets_section(meta: dict, targets) -> list[str]:
    """The predictive law against its targets, and what stands in the way of the missed ones."""
    h, h4 = 1e3 * meta["step_size"], 1e3 * meta["target_step"]
    lines = ["", "## The predictive law: its targets", "",
             f"At I = 1 kg.m2, Gauss-Seidel: the predictive law at h = {h:g} ms against each target, and at h = {h4:g} ms "
             f"against the thesis law at {h:g} ms (at least as good on every row).", "",
             f"| target | bound | predictive, {h:g} ms | met | predictive, {h4:g} ms | thesis law, {h:g} ms | {h4:g} ms beats thesis at {h:g} ms |",
             "|---|---|---|---|---|---|---|"]
    for t in targets:
        lines.append(f"| {_cell(t.name)} | {t.bound} | {_number(t.new_1ms)} | {'yes' if t.met_1ms else '**no**'} | "
                     f"{_number(t.new_4ms)} | {_number(t.thesis_1ms)} | {'yes' if t.beats_thesis_4ms else '**no**'} |")
    missed = [t for t in targets if not t.met_1ms]
    lost = [t for t in targets if not t.beats_thesis_4ms]
    limits = meta["physical_limits"]
    lines += ["", f"Met at {h:g} ms: {len(targets) - len(missed)} of {len(targets)}; at {h4:g} ms as good as the thesis law at "
              f"{h:g} ms: {len(targets) - len(lost)} of {len(targets)}."]
    if any(t.name.startswith("drop") for t in missed + lost):
        lines += ["", "**What stands in the way on the drop: the torque limit and the leg's inertia.** The ground is missing where "
                  "the nominal hopper finds it, and nothing the robot measures says so before the nominal touchdown. From there the "
                  f"leg is extended at the torque limit, {limits['leg_acceleration']:.0f} m/s2 (rho tau_lim / J: the reflected inertia "
                  f"moves like {limits['leg_mass']:.3g} kg at the toe): closing the 5 cm takes at least "
                  f"{limits['fastest_search_ms']:.1f} ms even if the leg never braked; the law's toe touched down "
                  f"{limits['search_delay_ms']:.1f} ms late. The impulse lost meanwhile is made up at the plan's force cap, "
                  f"{limits['force_cap']:.0f} N (the peak-force target leaves 10 % over F*_pk), for "
                  f"{limits['time_at_cap_ms']:.0f} ms of the stance: the CoM error left is what that cap allows. "
                  "A lighter leg searches faster: the inertia sweep below has the drop error against I."]
    return lines


def _predictive_sweep_section(data: dict, predictive_sweeps) -> list[str]:
    points, best, inertias = predictive_sweeps
    p = data["settings"]["predictive"]
    lines = ["", "## The predictive law: its sweep", "",
             "Its force-loop and CoM-loop bandwidths, each point run on the drop and the soft scenario in the reference (the "
             "law sampled and held at the co-simulation's step), with the thesis law's criterion: the worse of the two CoM "
             "deviations relative to the passive hopper's, ties to the least positive motor work.", "",
             "| force loop [Hz] | CoM loop [Hz] | drop max CoM error [mm] (x passive) | soft max CoM error [mm] (x passive) | score | "
             "motor work + [J] | claims that hold (of 3, 5, 6, 7a, 7b) |", "|---|---|---|---|---|---|---|"]
    for point in points:
        mark = " **best**" if point is best else ""
        lines.append(f"| {point.force_hz:g} | {point.retract_hz:g} | {point.drop.max_body_error_mm:.1f} ({point.drop_ratio:.2f}) | "
                     f"{point.soft.max_body_error_mm:.1f} ({point.soft_ratio:.2f}) | {point.score:.3f}{mark} | {point.motor_work:.1f} | "
                     f"{_claim_list(point.claims)} |")
    chosen = abs(best.force_hz - p["force_bandwidth"]) < 1e-9 and abs(best.retract_hz - p["com_bandwidth"]) < 1e-9
    lines += ["", f"Best: {best.force_hz:g} Hz force loop, {best.retract_hz:g} Hz CoM loop. "
              + ("The defaults are this point." if chosen else
                 f"**The defaults ({p['force_bandwidth']:g} / {p['com_bandwidth']:g} Hz) are not the sweep's best.**"),
              "", "Claim 7a counts F - F_d over 5 % of F*_pk after the late touchdown: for the thesis law an overshoot, for the "
              "predictive law the impulse it makes up on purpose (its plan is capped, the peak-force target is in the table above). "
              "Claim 6 fails where the motor's positive work on the disturbed runs exceeds the spring's: the law buys its "
              "small CoM error with motor work.",
              "", "### Reflected inertia", "",
              "The default bandwidths at each reflected inertia (the law predicts with the J it is given):", "",
              "| I [kg.m2] | drop max CoM error (x passive) | soft max CoM error (x passive) | drop / soft time in saturation [ms] "
              "| claims that hold (of 3, 5, 6, 7a, 7b) |", "|---|---|---|---|---|"]
    for point in inertias:
        lines.append(f"| {point.reflected_inertia:g} | {point.drop.max_body_error_mm:.1f} mm ({point.drop_ratio:.2f}) | "
                     f"{point.soft.max_body_error_mm:.1f} mm ({point.soft_ratio:.2f}) | {1e3 * point.drop.time_in_saturation:.1f} / "
                     f"{1e3 * point.soft.time_in_saturation:.1f} | {_claim_list(point.claims)} |")
    return lines


def _step_section(data: dict, step_points: dict, external: str | None = None) -> list[str]:
    lines = ["", "## Communication step", "",
             "Each force controller through the FMUs at each communication step (Gauss-Seidel): the undisturbed run against the "
             "passive hopper, the disturbed runs against the nominal trajectory; rejected means claims 3 and 5's criteria "
             "against the passive hopper."]
    for name, points in step_points.items():
        largest = data["step_sweep"][name]["largest_rejecting_step"] if "step_sweep" in data else None
        lines += ["", f"### {_title(name, external)}", "",
                  "| h [ms] | undisturbed max \\|y - y_passive\\| [mm] | undisturbed \\|W+\\| + \\|W-\\| [J] | drop / soft max CoM "
                  "error [mm] | drop / soft last-apex shift [ms] | drop / soft peak force [N] | drop / soft rejected |",
                  "|---|---|---|---|---|---|---|"]
        for p in points:
            lines.append(f"| {1e3 * p.step_size:g} | {p.undisturbed_deviation_mm:.3g} | {p.undisturbed_motor_work:.3g} | "
                         f"{p.drop_max_body_error_mm:.1f} / {p.soft_max_body_error_mm:.1f} | {p.drop_last_apex_shift_ms:.2f} / "
                         f"{p.soft_last_apex_shift_ms:.2f} | {p.drop_peak_force:.0f} / {p.soft_peak_force:.0f} | "
                         f"{'yes' if p.drop_rejected else 'no'} / {'yes' if p.soft_rejected else 'no'} |")
        lines += ["", (f"Largest step that still rejects both disturbances (every smaller one of the sweep too): {1e3 * largest:g} ms."
                       if largest else "No step of the sweep rejects both disturbances.")]
    return lines
