"""The figures of the README and of docs/, read from their text and compared with what their own
commands wrote.

Each entry of :data:`FIGURES` is a pattern in that text whose groups are printed numbers, and a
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
    """Whether ``value`` rounded to the precision of ``printed`` is ``printed``'s number; for a
    bound (``below 1e-10``, a figure that is numerical noise: docs/testing.md), whether the
    magnitude of ``value`` is below it."""
    if printed.startswith("below "):
        return abs(value) < float(printed.removeprefix("below "))
    if "e" in printed.lower():
        mantissa = printed.lower().split("e")[0].lstrip("+-")
        significant = len(mantissa.replace(".", "").lstrip("0"))
        return float(f"{value:.{significant - 1}e}") == float(printed)
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return round(value, decimals) == float(printed)


class Outputs:
    """What the README's commands wrote, in the folder they ran in."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.metrics = json.loads((folder / "reproduction" / "metrics.json").read_text())
        with open(folder / "sens" / "sensitivity.csv") as stream:
            self.sensitivity = sorted(csv.DictReader(stream), key=lambda row: float(row["step_size"]))
        self.terrain = {}
        for controller, name in (("force", "terrain"), ("predictive", "terrain-predictive")):
            with open(folder / name / "sweep.csv") as stream:
                self.terrain[controller] = sorted(csv.DictReader(stream), key=lambda row: int(row["terrain_seed"]))

    def claim(self, source: str, number: str, controller: str = "force") -> dict:
        return next(c for c in self.metrics["claims"][controller][source] if c["number"] == number)

    def measured(self, source: str, number: str, controller: str = "force") -> list[float]:
        """The numbers of a claim's "measured" text, in order."""
        return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", self.claim(source, number, controller)["measured"])]

    def target(self, name: str) -> dict:
        return next(row for row in self.metrics["targets"]["rows"] if row["name"].startswith(name))

    def limit(self, key: str) -> float:
        return self.metrics["targets"]["physical_limits"][key]

    def terrain_errors(self, controller: str) -> np.ndarray:
        return np.array([float(row["max_body_error_mm"]) for row in self.terrain[controller]])

    def terrain_valid(self, controller: str) -> int:
        return sum(row["physically_valid"] == "1" for row in self.terrain[controller])

    def columns(self, name: str) -> dict[str, np.ndarray]:
        with open(self.folder / name) as stream:
            rows = list(csv.reader(stream))
        data = np.array(rows[1:], dtype=float)
        return {column: data[:, i] for i, column in enumerate(rows[0])}

    def predictive_inertia(self, inertia: float) -> dict:
        return next(p for p in self.metrics["predictive_sweeps"]["inertias"] if p["reflected_inertia"] == inertia)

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
_BOUND = r"(below \d+\.?\d*(?:e-?\d+)?)"  # a figure that is noise, quoted as a bound

FIGURES: list[tuple[str, object]] = [
    # The reproduction table (reference column, then co-simulation column).
    (rf"reproduced \({_BOUND} mm, {_BOUND} J\)",
     lambda o: [o.claim("reference", "1")["values"][k] for k in ("max_deviation_mm", "motor_work_J")]),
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
    (rf"shown \({_NUMBER} N\)", lambda o: o.measured("reference", "7a")[:1]),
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
    # The predictive law: the introduction, the reproduction table, its section.
    (rf"passive one: {_NUMBER} mm, {_NUMBER} J of\s+motor work, where the thesis law drifts {_NUMBER} mm\), rejects soft ground "
     rf"to {_NUMBER} mm and the 5 cm drop\s+to {_NUMBER} mm",
     lambda o: [o.target("undisturbed: max")["new_1ms"], o.target("undisturbed: |W+|")["new_1ms"],
                o.target("undisturbed: max")["thesis_1ms"], o.target("soft: max CoM")["new_1ms"], o.target("drop: max CoM")["new_1ms"]]),
    (rf"\| reproduced \| reproduced \({_NUMBER} mm, {_NUMBER} J\) \|", lambda o: o.measured("cosim", "1", "predictive")),
    (rf"\| reproduced \| reproduced \({_NUMBER} vs {_NUMBER} mm, {_NUMBER} vs {_NUMBER} ms\) \|",
     lambda o: [o.run("drop/predictive", "cosim", "max_body_error_mm"), o.run("drop/passive", "cosim", "max_body_error_mm"),
                o.run("drop/predictive", "cosim", "last_apex_phase_shift_ms"), o.run("drop/passive", "cosim", "last_apex_phase_shift_ms")]),
    (rf"\| reproduced \| reproduced \({_NUMBER} vs {_NUMBER} mm\) \|",
     lambda o: [o.run("soft/predictive", "cosim", "max_body_error_mm"), o.run("soft/passive", "cosim", "max_body_error_mm")]),
    (rf"on the drop the spring does {_NUMBER} % of the positive work",
     lambda o: [100 * o.run("drop/predictive", "cosim", "spring_work_share")]),
    (rf"passive one with {_NUMBER} /\s+{_NUMBER} J of motor work",
     lambda o: [o.run("undisturbed/force", "cosim", "motor_positive_work"), o.run("undisturbed/force", "cosim", "motor_negative_work")]),
    *[(re.escape(f"| {label} | {bound} |") + rf" \**{_NUMBER}{re.escape(unit)}\** \| {_NUMBER}{re.escape(unit)} \| {_NUMBER}{re.escape(unit)} \|",
       lambda o, name=name: [o.target(name)[k] for k in ("new_1ms", "new_4ms", "thesis_1ms")])
      for label, bound, unit, name in (
          ("undisturbed: max \\|y - y_passive\\|", "0.1 mm", " mm", "undisturbed: max"),
          ("undisturbed: \\|W+\\| + \\|W-\\|", "0.01 J", " J", "undisturbed: |W+|"),
          ("drop: max CoM deviation", "10 mm", " mm", "drop: max CoM"),
          ("drop: apex after the drop hop", "2 mm from y0", " mm", "drop: largest |apex"),
          ("drop: last apex", "2 ms", " ms", "drop: |phase"),
          ("drop: peak toe force", "1.1 F*_pk", " F*_pk", "drop: peak"),
          ("soft: max CoM deviation", "10 mm", " mm", "soft: max CoM"),
          ("soft: apex after a soft hop", "2 mm from y0", " mm", "soft: largest |apex"),
          ("soft: last apex", "2 ms", " ms", "soft: |phase"),
          ("soft: peak toe force", "1.1 F*_pk", " F*_pk", "soft: peak"))],
    (rf"torque limit, {_NUMBER} m/s2 \(the reflected inertia moves like {_NUMBER} kg at the toe\), so closing the\s+5 cm takes "
     rf"at least {_NUMBER} ms even without braking, and the toe touched down {_NUMBER} ms late",
     lambda o: [o.limit(k) for k in ("leg_acceleration", "leg_mass", "fastest_search_ms", "search_delay_ms")]),
    (rf"at the plan's force cap for {_NUMBER} ms of the stance", lambda o: [o.limit("time_at_cap_ms")]),
    (rf"{_NUMBER} mm at 0.3 kg.m2, {_NUMBER} mm at 0.03 kg.m2",
     lambda o: [o.predictive_inertia(i)["drop_max_body_error_mm"] for i in (0.3, 0.03)]),
    (rf"on\s+the drop the motor does \+{_NUMBER} J and the spring {_NUMBER} % of the positive work",
     lambda o: [o.run("drop/predictive", "cosim", "motor_positive_work"), 100 * o.run("drop/predictive", "cosim", "spring_work_share")]),
    (rf"smaller than the thesis law's on\s+{_NUMBER} of 100 \(median {_NUMBER} mm against {_NUMBER} mm, worst {_NUMBER} mm against "
     rf"{_NUMBER} mm\), and it stays\s+physically valid on {_NUMBER} of them against {_NUMBER}",
     lambda o: [int((o.terrain_errors("predictive") < o.terrain_errors("force")).sum()),
                float(np.median(o.terrain_errors("predictive"))), float(np.median(o.terrain_errors("force"))),
                float(o.terrain_errors("predictive").max()), float(o.terrain_errors("force").max()),
                o.terrain_valid("predictive"), o.terrain_valid("force")]),
    (rf"rejects both\s+disturbances up to {_NUMBER} ms \(the thesis law up to {_NUMBER} ms",
     lambda o: [1e3 * o.metrics["step_sweep"][c]["largest_rejecting_step"] for c in ("predictive", "force")]),
    (rf"bandwidths, {_NUMBER} Hz force loop and {_NUMBER} Hz CoM loop, are the best of its sweep",
     lambda o: [o.metrics["predictive_sweeps"]["best"]["force_hz"], o.metrics["predictive_sweeps"]["best"]["retract_hz"]]),
    (rf"within\s+{_NUMBER} mm of the body on the first run",
     lambda o: [1e3 * _estimate_error(o.columns("drop-predictive.csv"))]),
    (rf"\(the second run: within {_NUMBER} mm of the nominal, estimate\s+within {_NUMBER} mm\)",
     lambda o: [1e3 * _nominal_error(o.columns("drop-predictive-jacobi.csv")), 1e3 * _estimate_error(o.columns("drop-predictive-jacobi.csv"))]),
    (rf"the stance impulse times one step per hop, {_NUMBER} mm after three hops",
     lambda o: [1e3 * _estimate_error(o.columns("drop-undated.csv"))]),
]


def _estimate_error(columns: dict) -> float:
    return float(np.abs(columns["controller.body_height_estimate"] - columns["plant.body_height"]).max())


def _nominal_error(columns: dict) -> float:
    return float(np.abs(columns["plant.body_height"] - _DEFAULTS.nominal().body_height_array(columns["time"])).max())


_TABLE_HEADER = ("| claim | thesis law: reference (continuous) | thesis law: co-simulation, 1 ms | "
                 "predictive law: reference (sampled, 1 ms) | predictive law: co-simulation, 1 ms |")
_TABLE_COLUMNS = (("force", "reference"), ("force", "cosim"), ("predictive", "reference"), ("predictive", "cosim"))


def _verdict_mismatches(readme: str, out: Outputs) -> list[str]:
    """The reproduction table's verdicts (each controller's reference and co-simulation column)
    against the report's."""
    section = readme.split(_TABLE_HEADER)[1].split("\n\n")[0]
    rows = [line.split(" | ") for line in section.strip().splitlines()[1:]]
    found = []
    for cells in rows:
        number = cells[0].lstrip("| ").split()[0]
        for (controller, source), cell in zip(_TABLE_COLUMNS, cells[1:], strict=True):
            says = not cell.strip().startswith(("not reproduced", "not shown"))
            if says != out.claim(source, number, controller)["holds"]:
                found.append(f"claim {number} ({controller}, {source}): the README says {'reproduced' if says else 'not reproduced'}")
    if len(rows) != len(out.metrics["claims"]["force"]["reference"]):
        found.append(f"the README's table has {len(rows)} claims, the report {len(out.metrics['claims']['force']['reference'])}")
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
