"""The targets of a controller on an uncertain robot: six robustness studies and their verdicts.

Each row of the targets table is one robustness study (:func:`cosim.studies.robustness.robustness_study`)
run for every controller asked for, and a verdict on its rows:

1. the nominal robot with ideal sensors, three nominal periods, undisturbed, drop and soft:
   the largest CoM deviation from the nominal hopper and the motor's work;
2. the box's 16 corners (mass, stiffness, reflected inertia, force offset) with noise and
   quantization, undisturbed for 20 s: physically valid, apex within 2 mm of y0 and hop period
   within 1 ms of nominal from the 5th hop on;
3. as 2 on 200 Latin-hypercube samples of the box;
4. the 16 corners in the drop and on soft ground, ten nominal periods: physically valid, CoM
   deviation within 25 mm, apex back within 2 mm of y0 from the 5th hop on (three hops after the
   disturbed one, the second);
5. random terrain for 20 s, seeds 0 to 99, the nominal robot: physically valid on 95 of 100;
6. as 5 with one sample of the box per seed (sample i on seed i): valid on 90 of 100.

Row 7 of the issue is rows 2 to 6 at another step (``step_sizes``). The studies' own outputs
(``robustness.csv`` and the rest) are kept per step and row; :func:`write_targets` adds
``targets.md`` and ``targets.json`` over them.
"""

from __future__ import annotations

import json
import math
import platform
import time
from dataclasses import dataclass
from pathlib import Path

from cosim.studies.robustness import robustness_study, summarize, write_robustness

__all__ = ["TargetStudy", "TargetEntry", "STUDIES", "BOX", "BOX_SETTINGS", "run_targets", "verdicts", "write_targets",
           "format_targets"]

# The uncertainty box of the issue: +-10 % on mass and stiffness, the reflected inertia from half
# to twice the model's, +-1 N on the force measurement (1e-4 m of deflection at 10 kN/m).
BOX = {"plant.body_mass": (9.0, 11.0), "plant.spring_stiffness": (9000.0, 11000.0),
       "plant.reflected_inertia": (0.5, 2.0), "sensors.spring_deflection_offset": (-1.0e-4, 1.0e-4)}
# Noise of 0.5 N on the force and a 4096-count encoder on the motor, in every box run.
BOX_SETTINGS = ("sensors.spring_deflection_noise=5e-05", "sensors.encoder_counts=4096")
# Random terrain changes after every liftoff; 60 changes cover the 55 or so hops of 20 s.
_TERRAIN = ("ground.terrain_hops=60",)
_LONG = 20.0  # [s]
_APEX_BOUND_MM, _PERIOD_BOUND_MS, _DEVIATION_BOUND_MM = 2.0, 1.0, 25.0


@dataclass(frozen=True)
class TargetStudy:
    """One row's robustness study: what it runs and the target it is judged by.

    Attributes
    ----------
    row : int
        The row of the targets table.
    name : str
        Folder and short name.
    scenarios : tuple of str
    box : dict
        Ranges varied (a range of one value is the nominal robot).
    corners : bool
    samples : int
    assignments : tuple of str
        ``--set`` values of every run.
    stop_time, hops : float or None
        Length of each run: seconds, or nominal periods.
    terrain_seeds : tuple of int, optional
    target : str
        The target as the issue states it.
    per_step : bool
        Run at every step asked for (row 1 runs at the first only).
    """

    row: int
    name: str
    scenarios: tuple[str, ...]
    box: dict
    corners: bool = True
    samples: int = 0
    assignments: tuple[str, ...] = ()
    stop_time: float | None = None
    hops: int | None = None
    terrain_seeds: tuple[int, ...] | None = None
    target: str = ""
    per_step: bool = True

    @property
    def sensors(self) -> bool:
        """The Sensors FMU goes in: a sensor error is set or varied."""
        return any(name.startswith("sensors.") for name in [*self.assignments, *self.box])


STUDIES = (
    TargetStudy(1, "nominal", ("undisturbed", "drop", "soft"), {"plant.body_mass": (10.0, 10.0)}, hops=3,
                target="<= 0.1 mm and <= 0.01 J undisturbed; drop <= 11.6 mm; soft <= 1.1 mm (CoM deviation, 3 periods)",
                per_step=False),
    TargetStudy(2, "corners", ("undisturbed",), BOX, assignments=BOX_SETTINGS, stop_time=_LONG,
                target="every run physically valid; apex within 2 mm of y0, period within 1 ms from hop 5"),
    TargetStudy(3, "samples", ("undisturbed",), BOX, corners=False, samples=200, assignments=BOX_SETTINGS, stop_time=_LONG,
                target="as 2, on every sample"),
    TargetStudy(4, "disturbed-corners", ("drop", "soft"), BOX, assignments=BOX_SETTINGS, hops=10,
                target="every run physically valid; CoM deviation <= 25 mm; apex within 2 mm of y0 from hop 5"),
    TargetStudy(5, "terrain", ("random",), {}, assignments=_TERRAIN, stop_time=_LONG, terrain_seeds=tuple(range(100)),
                target="physically valid on at least 95 of 100"),
    TargetStudy(6, "terrain-samples", ("random",), BOX, corners=False, samples=100, assignments=BOX_SETTINGS + _TERRAIN,
                stop_time=_LONG, terrain_seeds=tuple(range(100)), target="physically valid on at least 90 of 100"),
)


@dataclass(frozen=True)
class TargetEntry:
    """A controller of the user's in the table, beside ours (``--fmu controller=PATH``, ``--system``).

    Attributes
    ----------
    label : str
        Its column's name: the controller's file name, or the system file's.
    fmus : tuple of (str, str)
        Swaps as tasks name them (:attr:`cosim.studies.tasks.CosimTask.fmus`).
    system : str, optional
        The name in the bundle of its hopper SSP (:attr:`cosim.studies.tasks.CosimTask.system`).
    system_path : Path, optional
        That SSP here, for the nominal periods of its plant.
    """

    label: str
    fmus: tuple[tuple[str, str], ...] = ()
    system: str | None = None
    system_path: Path | None = None


def _stop_time(study: TargetStudy, controller: str, scenario: str, system_path: Path | None = None) -> float | None:
    """Seconds of each run: the study's, or its nominal periods of the controller's model (of
    the plant in ``system_path``, when given)."""
    if study.hops is None:
        return study.stop_time
    from cosim.hopper.systems import prepare_system

    return prepare_system(scenario, controller, system_path, assignments=list(study.assignments), sensors=study.sensors,
                          hops=study.hops).experiment.stop


def run_targets(controllers: list[str], step_sizes: list[float], executor, out_dir: Path, studies=STUDIES,
                progress=None, external: TargetEntry | None = None) -> dict:
    """Run every study for every controller (rows 2 on at every step, row 1 at the first) and
    write each study's outputs under ``out_dir/<step in ms>ms/<name>/``; returns the studies'
    rows by (step, name) and the wall time of each. ``external`` is judged after ours, in the
    thesis law's shipped system with its swaps (or in its own), under its label."""
    labels = [*controllers, *([external.label] if external is not None else [])]
    results: dict = {"controllers": labels, "step_sizes": step_sizes, "studies": {}, "wall_time_s": {}}
    for step in step_sizes:
        for study in studies:
            if not study.per_step and step != step_sizes[0]:
                continue
            started = time.perf_counter()
            rows = []
            for scenario in study.scenarios:
                if progress is not None:
                    progress(f"row {study.row} ({study.name}), {scenario}, h = {1e3 * step:g} ms")
                options = dict(corners=study.corners, samples=study.samples, step_size=step, assignments=study.assignments,
                               sensors=study.sensors, terrain_seeds=list(study.terrain_seeds) if study.terrain_seeds else None)
                if controllers:
                    found = robustness_study(controllers, [scenario], study.box, executor,
                                             stop_time=_stop_time(study, controllers[0], scenario), **options)
                    rows += found["rows"]
                if external is not None:
                    found = robustness_study(["force"], [scenario], study.box, executor, fmus=external.fmus,
                                             system=external.system, label=external.label,
                                             stop_time=_stop_time(study, "force", scenario, external.system_path), **options)
                    rows += found["rows"]
            merged = {**found, "rows": rows, "scenarios": list(study.scenarios), "controllers": labels}
            folder = out_dir / f"{1e3 * step:g}ms" / study.name
            write_robustness(merged, summarize(merged), folder)
            key = f"{1e3 * step:g}ms/{study.name}"
            results["studies"][key] = rows
            results["wall_time_s"][key] = time.perf_counter() - started
    return results


def _finite(values) -> list[float]:
    return [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]


def _largest(rows: list[dict], key: str) -> float:
    values = _finite(r.get(key, math.nan) for r in rows)
    return max(values) if values else math.nan


_SHOWN_MISSES = 2  # runs listed per scenario of a missed row


def _miss(study: TargetStudy, row: dict) -> dict:
    """A run that missed its target: the case, the values that made it, and what it measured."""
    keys = list(study.box) + (["ground.terrain_seed"] if study.terrain_seeds else [])
    numbers = ("physically_valid", "max_com_deviation_mm", "apex_error_mm", "period_error_ms", "time_in_saturation_s")
    return {"scenario": row["scenario"], "case": f"{row['case']} {row['index']}", **{k: row.get(k) for k in keys},
            **{k: row.get(k) for k in numbers}, "error": row.get("error", "")}


def _row_verdict(study: TargetStudy, rows: list[dict]) -> dict:
    """What row ``study.row`` measured on ``rows`` (one controller's) and whether it met its target;
    ``misses`` lists the first runs that missed it."""
    valid = sum(int(r.get("physically_valid", 0)) for r in rows)
    out = {"runs": len(rows), "valid": valid, "failed_runs": sum(1 for r in rows if r.get("error"))}
    good: list[dict] = []
    if study.row == 1:
        by = {r["scenario"]: r for r in rows}
        und = by.get("undisturbed", {})
        work = und.get("motor_positive_work_J", math.nan) + abs(und.get("motor_negative_work_J", math.nan))
        out.update(undisturbed_mm=und.get("max_com_deviation_mm", math.nan), undisturbed_work_J=work,
                   drop_mm=by.get("drop", {}).get("max_com_deviation_mm", math.nan),
                   soft_mm=by.get("soft", {}).get("max_com_deviation_mm", math.nan))
        out["met"] = bool(out["undisturbed_mm"] <= 0.1 and work <= 0.01 and out["drop_mm"] <= 11.6 and out["soft_mm"] <= 1.1)
        good = rows if out["met"] else []
    elif study.row in (2, 3):
        good = [r for r in rows if r.get("physically_valid") and r.get("apex_error_mm", math.inf) <= _APEX_BOUND_MM
                and r.get("period_error_ms", math.inf) <= _PERIOD_BOUND_MS]
        out.update(meeting=len(good), apex_max_mm=_largest(rows, "apex_error_mm"), period_max_ms=_largest(rows, "period_error_ms"))
        out["met"] = len(good) == len(rows)
    elif study.row == 4:
        out["by_scenario"] = {}
        for scenario in study.scenarios:
            mine = [r for r in rows if r["scenario"] == scenario]
            meeting = [r for r in mine if r.get("physically_valid")
                       and r.get("max_com_deviation_mm", math.inf) <= _DEVIATION_BOUND_MM
                       and r.get("apex_error_mm", math.inf) <= _APEX_BOUND_MM]
            good += meeting
            out["by_scenario"][scenario] = {"runs": len(mine), "meeting": len(meeting),
                                            "valid": sum(int(r.get("physically_valid", 0)) for r in mine),
                                            "deviation_max_mm": _largest(mine, "max_com_deviation_mm"),
                                            "apex_max_mm": _largest(mine, "apex_error_mm")}
        out["meeting"] = sum(s["meeting"] for s in out["by_scenario"].values())
        out["met"] = out["meeting"] == len(rows)
    else:
        needed = 95 if study.row == 5 else 90
        out["needed"] = needed
        out["met"] = valid >= needed * len(rows) / 100.0
        good = [r for r in rows if r.get("physically_valid")]
    if study.row != 1:
        kept = {id(r) for r in good}
        out["misses"] = [_miss(study, r) for scenario in study.scenarios
                         for r in [r for r in rows if r["scenario"] == scenario and id(r) not in kept][:_SHOWN_MISSES]]
        out["missed_runs"] = len(rows) - len(kept)
    return out


def verdicts(results: dict, studies=STUDIES) -> list[dict]:
    """One entry per (row, step, controller) with what was measured and the verdict."""
    entries = []
    for step in results["step_sizes"]:
        for study in studies:
            key = f"{1e3 * step:g}ms/{study.name}"
            if key not in results["studies"]:
                continue
            for controller in results["controllers"]:
                rows = [r for r in results["studies"][key] if r["controller"] == controller]
                entries.append({"row": study.row, "name": study.name, "step_size": step, "controller": controller,
                                "target": study.target, **_row_verdict(study, rows)})
    return entries


def _cell(entry: dict) -> str:
    """The measured value of a row, short."""
    row = entry["row"]
    if row == 1:
        return (f"{entry['undisturbed_mm']:.3g} mm, {entry['undisturbed_work_J']:.2g} J; drop {entry['drop_mm']:.4g} mm; "
                f"soft {entry['soft_mm']:.3g} mm")
    if row in (2, 3):
        return (f"{entry['meeting']}/{entry['runs']} meet ({entry['valid']} valid); apex <= {entry['apex_max_mm']:.3g} mm, "
                f"period <= {entry['period_max_ms']:.3g} ms")
    if row == 4:
        return "; ".join(f"{s}: {v['meeting']}/{v['runs']} meet ({v['valid']} valid), CoM <= {v['deviation_max_mm']:.3g} mm, "
                         f"apex <= {v['apex_max_mm']:.3g} mm" for s, v in entry["by_scenario"].items())
    return f"{entry['valid']}/{entry['runs']} valid"


def format_targets(results: dict, entries: list[dict], law_names: dict[str, str]) -> list[str]:
    """The targets table in Markdown: a line per row and step, a column per controller."""
    controllers = results["controllers"]
    header = "| # | case | h | target | " + " | ".join(law_names.get(c, c) for c in controllers) + " |"
    lines = [header, "|---|---|---|---|" + "---|" * len(controllers)]
    keyed = {(e["row"], e["step_size"], e["controller"]): e for e in entries}
    for step in results["step_sizes"]:
        for study in STUDIES:
            if (study.row, step, controllers[0]) not in keyed:
                continue
            cells = []
            for c in controllers:
                e = keyed[(study.row, step, c)]
                cells.append(f"{_cell(e)} ({'met' if e['met'] else '**missed**'})")
            lines.append(f"| {study.row if step == results['step_sizes'][0] else 7} | {study.name} | {1e3 * step:g} ms | "
                         f"{study.target} | " + " | ".join(cells) + " |")
    return lines


def write_targets(results: dict, entries: list[dict], out_dir: Path, law_names: dict[str, str], command: str) -> list[Path]:
    """``targets.md`` and ``targets.json`` (the verdicts, where and when they were measured) into ``out_dir``."""
    from toolchain.atomic import write_atomically

    measured = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {platform.python_implementation()} "
                f"{platform.python_version()}", "command": command, "wall_time_s": results["wall_time_s"]}
    table = format_targets(results, entries, law_names)
    text = ["# Targets on an uncertain robot", "",
            f"Measured {measured['date']} ({measured['machine']}) by `{command}`; each row's runs are in its folder.", "",
            *table, ""]
    paths = [out_dir / "targets.md", out_dir / "targets.json"]
    write_atomically(paths[0], "\n".join(text).encode())
    payload = {"measured": measured, "controllers": results["controllers"], "law_names": law_names,
               "step_sizes": results["step_sizes"], "entries": entries, "table": table}
    write_atomically(paths[1], json.dumps(payload, indent=1, allow_nan=True).encode())
    return paths
