"""The README's figures, read from its text and compared with what the README's own commands wrote.

Each entry of :data:`FIGURES` is a pattern in the README whose groups are printed numbers, and a
function of the commands' outputs giving the values they stand for. A printed number matches
when the value, rounded as the README prints it (same decimals, or same significant digits in
``e`` notation), reads as that number: so the README may round, but not drift.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from controller import ForceControllerParameters

__all__ = ["FIGURES", "check_readme_figures", "reads_as"]


def reads_as(printed: str, value: float) -> bool:
    """Whether ``value`` rounded to the precision of ``printed`` is ``printed``'s number."""
    if "e" in printed.lower():
        mantissa = printed.lower().split("e")[0].lstrip("+-")
        significant = len(mantissa.replace(".", "").lstrip("0"))
        return float(f"{value:.{significant - 1}e}") == float(printed)
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return round(value, decimals) == float(printed)


class Outputs:
    """What the README's commands wrote, in the folder they ran in."""

    def __init__(self, folder: Path) -> None:
        self.metrics = json.loads((folder / "reproduction" / "metrics.json").read_text())
        with open(folder / "sens" / "sensitivity.csv") as stream:
            self.sensitivity = sorted(csv.DictReader(stream), key=lambda row: float(row["step_size"]))

    def claim(self, source: str, number: str) -> dict:
        return next(c for c in self.metrics["claims"][source] if c["number"] == number)

    def measured(self, source: str, number: str) -> list[float]:
        """The numbers of a claim's "measured" text, in order."""
        return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", self.claim(source, number)["measured"])]

    def run(self, name: str, source: str, key: str) -> float:
        return self.metrics["runs"][name][source][key]

    def gain_point(self, force_hz: float, retract_hz: float) -> dict:
        return next(p for p in self.metrics["gain_sweep"]["points"] if (p["force_hz"], p["retract_hz"]) == (force_hz, retract_hz))

    def order(self, column: str) -> float:
        steps = np.log([float(r["step_size"]) for r in self.sensitivity])
        errors = np.log([float(r[column]) for r in self.sensitivity])
        return float(np.polyfit(steps, errors, 1)[0])


def _largest_rejecting_ms(out: Outputs) -> float:
    return max(float(r["step_size"]) for r in out.sensitivity if r["disturbance_rejected"] == "1") * 1e3


_DEFAULTS = ForceControllerParameters()
_NUMBER = r"([-+]?\d+\.?\d*(?:e-?\d+)?)"

FIGURES: list[tuple[str, object]] = [
    # The reproduction table (reference column, then co-simulation column).
    (rf"reproduced \({_NUMBER} mm, {_NUMBER} J\)", lambda o: o.measured("reference", "1")),
    (rf"drifts {_NUMBER} mm from the passive one and the motor does {_NUMBER} / {_NUMBER} J",
     lambda o: [o.measured("cosim", "1")[0], o.run("undisturbed/force", "cosim", "motor_positive_work"),
                o.run("undisturbed/force", "cosim", "motor_negative_work")]),
    (rf"reproduced \({_NUMBER} N, {_NUMBER} ms\)", lambda o: [o.measured("reference", "2")[i] for i in (0, 2)]),
    (rf"reproduced \({_NUMBER} vs {_NUMBER} mm, {_NUMBER} vs {_NUMBER} ms\)",
     lambda o: [o.run("drop/force", "reference", "max_body_error_mm"), o.run("drop/passive", "reference", "max_body_error_mm"),
                o.run("drop/force", "reference", "last_apex_phase_shift_ms"),
                o.run("drop/passive", "reference", "last_apex_phase_shift_ms")]),
    (rf"reproduced \({_NUMBER} s, {_NUMBER} N\)", lambda o: [o.measured("reference", "4")[i] for i in (0, 2)]),
    (rf"reproduced \({_NUMBER} vs {_NUMBER} mm\)",
     lambda o: [o.run("soft/force", "reference", "max_body_error_mm"), o.run("soft/passive", "reference", "max_body_error_mm")]),
    (rf"reproduced \({_NUMBER}-{_NUMBER} %\)",
     lambda o: [100 * min(o.run(f"{s}/force", "reference", "spring_work_share") for s in ("undisturbed", "drop", "soft")),
                100 * max(o.run(f"{s}/force", "reference", "spring_work_share") for s in ("undisturbed", "drop", "soft"))]),
    (rf"reproduced \({_NUMBER} N\)", lambda o: o.measured("reference", "7a")[:1]),
    (rf"the apex after the second soft hop is {_NUMBER} mm \*higher\*", lambda o: o.measured("reference", "7b")[1:2]),
    # Step-size sensitivity (the README's sweep command, 16 ms down to 0.25 ms).
    (rf"observed order {_NUMBER} \(RMS\) and {_NUMBER} \(max\)",
     lambda o: [o.order("rms_body_error_mm"), o.order("max_body_error_mm")]),
    (rf"still rejected at {_NUMBER} ms\s+\(a {_NUMBER} Hz controller\) and no longer at {_NUMBER} ms",
     lambda o: [_largest_rejecting_ms(o), 1e3 / _largest_rejecting_ms(o),
                min(float(r["step_size"]) for r in o.sensitivity if float(r["step_size"]) * 1e3 > _largest_rejecting_ms(o)) * 1e3]),
    # Default gains and the gain sweep.
    (rf"\*\*{_NUMBER} Hz\s+force loop, {_NUMBER} Hz retract loop\*\*",
     lambda o: [o.metrics["gain_sweep"]["best"]["force_hz"], o.metrics["gain_sweep"]["best"]["retract_hz"]]),
    (rf"`force_kp` {_NUMBER} N.m/rad, `force_kd` {_NUMBER} N.m.s/rad,\s+`retract_kp` {_NUMBER} N.m/rad, `retract_kd` {_NUMBER}",
     lambda o: [_DEFAULTS.force_kp, _DEFAULTS.force_kd, _DEFAULTS.retract_kp, _DEFAULTS.retract_kd]),
    (rf"score {_NUMBER} \(the soft run's CoM deviation\s+is {_NUMBER} % of the passive one's, the drop's {_NUMBER} %\)",
     lambda o: [o.metrics["gain_sweep"]["best"][k] * f for k, f in (("score", 1), ("soft_ratio", 100), ("drop_ratio", 100))]),
    (rf"\({_NUMBER} mm CoM error at 40 Hz\) but drives the leg hard into the\s+lowered ground \({_NUMBER} mm",
     lambda o: [o.gain_point(40.0, 10.0)["soft_max_body_error_mm"], o.gain_point(40.0, 10.0)["drop_max_body_error_mm"]]),
    (rf"\({_NUMBER} mm at\s+10 Hz\)", lambda o: [o.gain_point(10.0, 10.0)["drop_max_body_error_mm"]]),
]


def _verdict_mismatches(readme: str, out: Outputs) -> list[str]:
    """The reproduction table's verdicts (reference and co-simulation column) against the report's."""
    section = readme.split("| claim | reference (continuous controller) | co-simulation, 1 ms |")[1].split("\n\n")[0]
    rows = [line.split(" | ") for line in section.strip().splitlines()[1:]]
    found = []
    for cells in rows:
        number = cells[0].lstrip("| ").split()[0]
        for source, cell in (("reference", cells[1]), ("cosim", cells[2])):
            says = not cell.strip().startswith("not reproduced")
            if says != out.claim(source, number)["holds"]:
                found.append(f"claim {number} ({source}): the README says {'reproduced' if says else 'not reproduced'}")
    if len(rows) != len(out.metrics["claims"]["reference"]):
        found.append(f"the README's table has {len(rows)} claims, the report {len(out.metrics['claims']['reference'])}")
    return found


def check_readme_figures(readme: str, folder: Path) -> list[str]:
    """Every mismatch between the README's figures and the outputs in ``folder``, as text."""
    out = Outputs(folder)
    found = _verdict_mismatches(readme, out)
    for pattern, values_of in FIGURES:
        match = re.search(pattern, readme)
        if match is None:
            found.append(f"not in the README: {pattern}")
            continue
        values = list(values_of(out))
        for printed, value in zip(match.groups(), values, strict=True):
            if not reads_as(printed, value):
                found.append(f"README prints {printed} in {match.group(0)!r}, the outputs give {value!r}")
    return found
