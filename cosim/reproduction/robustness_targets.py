"""The robustness targets in the reproduction report: the table ``robustness-targets`` measured,
and row 1 measured again by this reproduction.

The six studies behind the table take some eleven minutes on two cores, too long for the main
job; the report shows the table of a ``targets.json`` (``reproduce --targets FILE``, by default the
one shipped with the project, measured as its header says) and re-measures the cheap row, the
adaptive and thesis laws on their own robot, so a reader sees the shipped numbers hold here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

__all__ = ["SHIPPED_TARGETS", "load_targets", "nominal_row", "targets_section"]

SHIPPED_TARGETS = Path(__file__).resolve().parent / "data" / "robustness-targets.json"


def load_targets(path: Path | None) -> dict | None:
    """The ``targets.json`` at ``path`` (default the shipped one); None when there is none."""
    path = SHIPPED_TARGETS if path is None else Path(path)
    if not path.exists():
        return None
    return json.loads(path.read_text())


def nominal_row(controllers: list[str], step_size: float, build_dir: Path | None = None) -> dict:
    """Row 1 of the targets measured now: each law on its own robot, three nominal periods, the
    largest CoM deviation from the nominal hopper per scenario and the undisturbed motor work,
    judged as the robustness study judges its runs (``build_dir``: where the FMUs are, default the
    cache)."""
    from cosim.errors import CosimError
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.robustness import run_robustness_task
    from cosim.studies.tasks import CosimTask

    folder = builtin_set("2", build_dir)[0].parent  # every stale FMU built there

    measured = {}
    for controller in controllers:
        row = {}
        for scenario in ("undisturbed", "drop", "soft"):
            outcome = run_robustness_task(CosimTask(scenario, controller, step_size), folder)
            if outcome.error:
                raise CosimError(f"row 1 of the robustness targets, {controller} in {scenario}: {outcome.error}")
            verdict = outcome.metrics
            row[f"{scenario}_mm"] = verdict["max_com_deviation_mm"]
            if scenario == "undisturbed":
                row["undisturbed_work_J"] = verdict["motor_positive_work_J"] + abs(verdict["motor_negative_work_J"])
        measured[controller] = row
    return measured


def _number(value) -> str:
    return f"{value:.4g}" if isinstance(value, (int, float)) and math.isfinite(value) else "n/a"


def targets_section(targets: dict | None, source: str, live: dict, law_names: dict[str, str]) -> list[str]:
    """The report's section: the table, what missed it, and row 1 again."""
    lines = ["", "## The laws on an uncertain robot: the robustness targets", ""]
    if targets is None:
        lines += ["No targets.json given and none shipped: run `hopper-cosim robustness-targets --out-dir DIR` and "
                  "`hopper-cosim reproduce --targets DIR/targets.json`."]
        return lines + _live_table(live, law_names)
    measured = targets["measured"]
    lines += [f"From {source}, measured {measured['date']} ({measured['machine']}) by `{measured['command']}`; not re-run by this "
              "reproduction (the six studies take some eleven minutes on two cores). Row 7 is rows 2 to 6 at the second step. "
              "Each run is judged against the law's nominal hopper (`docs/robustness.md`).", "", *targets["table"], ""]
    missed = [e for e in targets["entries"] if not e["met"]]
    if missed:
        lines += ["What missed its target, with the first two runs per scenario that missed it where not every run did (the physics "
                  "of each miss is in `docs/robustness.md`):", ""]
    first_step = targets["step_sizes"][0] if targets.get("step_sizes") else None
    for entry in missed:
        law = law_names.get(entry["controller"], entry["controller"])
        # Named as the table names it: rows 2 to 6 at the second step are its row 7.
        row = (f"row {entry['row']} ({entry['name']}" if entry.get("step_size") == first_step else
               f"row 7 ({entry['name']}, row {entry['row']}'s study")
        lines.append(f"- {row}, h = {1e3 * entry['step_size']:g} ms), {law}: "
                     f"{entry.get('missed_runs', '')} of {entry['runs']} runs missed" if entry["row"] != 1 else
                     f"- row 1, {law}: undisturbed {_number(entry['undisturbed_mm'])} mm / {_number(entry['undisturbed_work_J'])} J, "
                     f"drop {_number(entry['drop_mm'])} mm, soft {_number(entry['soft_mm'])} mm")
        if entry.get("missed_runs") == entry["runs"]:
            continue  # every run missed: no run stands for the others
        for miss in entry.get("misses", []):
            values = ", ".join(f"{k.split('.', 1)[1]} {v:g}" for k, v in miss.items() if "." in k and isinstance(v, (int, float)))
            lines.append(f"  - {miss['scenario']}, {miss['case']} ({values}): valid {miss['physically_valid']}, CoM "
                         f"{_number(miss['max_com_deviation_mm'])} mm, apex {_number(miss['apex_error_mm'])} mm, period "
                         f"{_number(miss['period_error_ms'])} ms, {_number(miss['time_in_saturation_s'])} s at the torque limit"
                         + (f", failed: {miss['error']}" if miss["error"] else ""))
    return lines + _live_table(live, law_names)


def _live_table(live: dict, law_names: dict[str, str]) -> list[str]:
    """Row 1 as this reproduction measured it."""
    lines = ["", "Row 1 measured by this reproduction (Gauss-Seidel, three nominal periods, CoM deviation from the nominal "
             "hopper):", "", "| law | undisturbed [mm] | undisturbed motor work [J] | drop [mm] | soft [mm] |", "|---|---|---|---|---|"]
    for controller, row in live.items():
        lines.append(f"| {law_names.get(controller, controller)} | {_number(row['undisturbed_mm'])} | "
                     f"{_number(row['undisturbed_work_J'])} | {_number(row['drop_mm'])} | {_number(row['soft_mm'])} |")
    return lines
