"""``sweep --step-sizes`` of a system the monolithic reference does not describe: a system file
(TOML or SSP, ours or another tool's), or our hopper with a component swapped for an FMU of the
user's (``--fmu``). The reference is then the system itself at a finer step
(:mod:`cosim.studies.system_steps`)."""

from __future__ import annotations

import argparse
import sys
import time

from cosim.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    journaled_executor,
    output_folder,
    report_failed_runs,
    sweep_output_folder,
)
from cosim.files import write_rows_atomically

__all__ = ["needs_system_study", "system_step_sweep", "system_grid_sweep", "system_robustness", "system_and_outputs"]


def needs_system_study(args: argparse.Namespace) -> bool:
    """Whether this sweep judges a system against itself at a finer step: a step-size study of
    a system file or with a swapped FMU (our reference runs only our own controllers)."""
    return (args.system is not None or bool(args.fmu)) and not args.grid and not args.terrain_seeds


def system_and_outputs(args: argparse.Namespace):
    """The system the words describe, the outputs it judges and why those (the default, or as
    asked); every problem is bad input, before any run.

    Raises
    ------
    BadInput
        For a system that does not check or an output it lacks.
    """
    from cosim.errors import SystemDescriptionError
    from cosim.hopper.systems import prepare_system
    from cosim.studies.system_runs import check_outputs, real_outputs
    from cosim.studies.system_steps import default_outputs

    try:
        system = prepare_system(getattr(args, "scenario", None), getattr(args, "controller", None) or "force", args.system,
                                step_size=getattr(args, "step_size", None), stop_time=getattr(args, "stop_time", None),
                                coupling=args.coupling, assignments=list(args.set or []), hops=getattr(args, "hops", None),
                                fmu_overrides=list(args.fmu or []), sensors=args.sensors, fmi_version=getattr(args, "fmi_version", "2"))
        available = real_outputs(system)
        outputs, why = (list(dict.fromkeys(args.outputs)), "as asked") if args.outputs else default_outputs(available)
        check_outputs(outputs, available)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    print(f"judged outputs ({why if args.outputs else 'the default: ' + why}; --outputs INST.VAR ... to choose): {', '.join(outputs)}")
    return system, outputs


def _check_values(system, variants: dict[str, list], labels: dict[str, str]) -> None:
    """Each value of each name, alone, as a run would set it: names, types and the FMUs' own
    checks at initialization, before the first run; ``labels`` says what the user typed for each name."""
    from cosim.errors import SystemDescriptionError
    from cosim.studies.checks import initializes

    problems = []
    for name, values in variants.items():
        for value in dict.fromkeys(values):
            said = labels[name]
            try:
                refusal, _ = initializes(system.with_start_values({name: value}, {name: said}))
            except SystemDescriptionError as error:
                problems += [p if p.startswith("--") else f"{said}: {p}" for p in error.problems]
                continue
            if refusal is not None:
                problems.append(f"{said}: {refusal}")
    if problems:
        raise BadInput("\n".join(dict.fromkeys(problems)))


def _finish(rows: list[dict], started: float, files: list, where: str) -> int:
    print(f"{len(rows)} runs on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
    return report_failed_runs([r for r in rows if r["error"]], len(rows))


def system_grid_sweep(args: argparse.Namespace) -> int:
    """``sweep --system FILE --grid ...`` (and ``--terrain-seeds``, a grid of ``ground.terrain_seed``):
    every point judged by its outputs (:mod:`cosim.studies.system_stats`), into ``sweep.csv``."""
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.executors import bundle_fmus
    from cosim.studies.grid import parse_grid, parse_seeds
    from cosim.studies.system_runs import shippable
    from cosim.studies.system_stats import system_grid_study

    try:
        grid = parse_grid(args.grid or [])
        if args.terrain_seeds:
            grid["ground.terrain_seed"] = parse_seeds(args.terrain_seeds)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    system, outputs = system_and_outputs(args)
    _check_values(system, grid, {name: f"--grid {name}={','.join(map(str, values))}" for name, values in grid.items()})
    out = sweep_output_folder(args)
    _, files = shippable(system)
    bundle = bundle_fmus(builtin_set(args.fmi_version), files)
    executor, journal = journaled_executor(args, out, {
        "system": args.system, "scenario": args.scenario, "controller": args.controller, "grid": grid,
        "step_sizes": args.step_sizes, "coupling": system.experiment.coupling, "set": list(args.set or []),
        "fmu": list(args.fmu or []), "sensors": args.sensors, "fmi_version": args.fmi_version, "outputs": outputs,
        "fmus": bundle["digest"]}, bundle)
    started = time.perf_counter()
    with executor:
        from cosim.cli.progress import TaskProgress

        executor.progress = TaskProgress("sweep")
        study = system_grid_study(system, grid, executor, outputs, args.step_sizes or ())
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
    journal.remove()
    write_rows_atomically(out / "sweep.csv", study["rows"])
    return _finish(study["rows"], started, [out / "sweep.csv"], where)


def system_robustness(args: argparse.Namespace, box: dict) -> int:
    """``robustness --system FILE --vary ...``: the box's corners and samples judged by their
    outputs against the nominal run, into ``robustness.csv`` and ``summary.md``."""
    from cosim.files import write_atomically
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.executors import bundle_fmus, make_executor
    from cosim.studies.system_runs import shippable
    from cosim.studies.system_stats import system_box_study

    system, outputs = system_and_outputs(args)
    _check_values(system, {name: list(ends) for name, ends in box.items()},
                  {name: f"--vary {name}={low:g}:{high:g}" for name, (low, high) in box.items()})
    out = output_folder(args.out, "--out-dir")
    if (out / "robustness.csv").exists() and not args.force:
        raise BadInput(f"--out-dir {args.out}: holds robustness.csv from an earlier study; give another folder, or --force to replace it")
    _, files = shippable(system)
    started = time.perf_counter()
    with make_executor(bundle_fmus(builtin_set("2"), files), args.scheduler, args.processes, 1) as executor:
        from cosim.cli.progress import TaskProgress

        executor.progress = TaskProgress("robustness")
        study = system_box_study(system, box, executor, outputs, corners=not args.no_corners, samples=args.samples or 0,
                                 sampling=args.sampling, seed=args.seed)
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
    rows = study["rows"]
    write_rows_atomically(out / "robustness.csv", rows)
    good = [r for r in rows if not r["error"]]
    table = ["| output | min | max | largest deviation from the nominal run |", "|---|---|---|---|"]
    table += [f"| {name} | {min(r[f'{name}:min'] for r in good):.6g} | {max(r[f'{name}:max'] for r in good):.6g} | "
              f"{max(r[f'{name}:max_deviation'] for r in good):.6g} |" for name in outputs if good]
    lines = [f"# Robustness of {args.system}", "", f"{len(rows)} runs over {', '.join(f'{k} {lo:g} to {hi:g}' for k, (lo, hi) in box.items())}; "
             f"{len(rows) - len(good)} failed.", "", *table, "", *[f"- failed: {r['case']} {r['index']}: {r['error']}" for r in rows if r["error"]]]
    write_atomically(out / "summary.md", "\n".join(lines) + "\n")
    print("\n".join(table))
    return _finish(rows, started, [out / "robustness.csv", out / "summary.md"], where)


def system_step_sweep(args: argparse.Namespace) -> int:
    """The step-size study of ``--system`` or of the hopper with ``--fmu`` swaps."""
    from cosim.cli.progress import TaskProgress
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.executors import bundle_fmus
    from cosim.studies.system_runs import shippable
    from cosim.studies.system_steps import REFERENCE_DIVISOR, format_orders, system_step_study, write_system_steps

    steps = sorted(set(args.step_sizes or []))
    if len(steps) < 2:
        raise BadInput(f"--step-sizes: a step-size study needs at least two steps, got {len(steps)}; "
                       "for one run of a system use 'hopper-cosim run --system ...'")
    system, outputs = system_and_outputs(args)
    _, files = shippable(system)
    bundle = bundle_fmus(builtin_set(args.fmi_version), files)
    out = sweep_output_folder(args)
    executor, journal = journaled_executor(args, out, {
        "system": args.system, "scenario": args.scenario, "controller": args.controller, "step_sizes": steps,
        "coupling": system.experiment.coupling, "set": list(args.set or []), "fmu": list(args.fmu or []), "sensors": args.sensors,
        "fmi_version": args.fmi_version, "outputs": outputs, "fmus": bundle["digest"]}, bundle)
    started = time.perf_counter()
    with executor:
        executor.progress = TaskProgress("sweep")
        study = system_step_study(system, steps, executor, outputs, name=_described(args))
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
    journal.remove()
    files_written = write_system_steps(study, out)
    print(f"{len(steps)} step sizes and a reference run at h = {study['reference_step']:g} s (the finest / {REFERENCE_DIVISOR}) "
          f"of {study['name']} ({study['coupling']}) on {where} ({time.perf_counter() - started:.1f} s); "
          f"wrote {', '.join(map(str, files_written))}")
    for line in format_orders(study):
        print(line)
    failed = [r for r in study["rows"] if r["error"]]
    if study["reference_error"]:
        print(f"hopper-cosim: the reference run at h = {study['reference_step']:g} s failed: {study['reference_error']}", file=sys.stderr)
    for row in failed:
        print(f"hopper-cosim: warning: run failed (h = {row['step_size']:g} s): {row['error']}", file=sys.stderr)
    return EXIT_FAILED if failed or study["reference_error"] else EXIT_OK


def _described(args: argparse.Namespace) -> str:
    """The system as the user named it: its file, or the hopper with what was swapped in."""
    swaps = ", ".join(args.fmu or [])
    if args.system is not None:
        return args.system + (f" with {swaps}" if swaps else "")
    return f"the {args.scenario or 'shipped'} hopper with {swaps}"
