"""``sweep`` and ``reproduce``: many runs, on local processes or a Dask cluster."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cosim.cli.common import EXIT_OK, BadInput, journaled_executor, output_folder, report_failed_runs, sweep_output_folder
from cosim.cli.system_sweeps import needs_system_study, system_grid_sweep, system_step_sweep

__all__ = ["sweep_command", "reproduce_command"]


def reproduce_command(args: argparse.Namespace) -> int:
    from cosim.cli.progress import TaskProgress
    from cosim.errors import SystemDescriptionError
    from cosim.reproduction.external import external_controller
    from cosim.reproduction.study import FORCE_CONTROLLERS, check_controllers, reproduce
    from cosim.studies.executors import default_processes

    try:
        controllers = check_controllers(args.controller or FORCE_CONTROLLERS)
        processes = default_processes()  # a bad HOPPER_COSIM_PROCESSES refused before the output folder is made
        # The user's controller, checked (loads, wires, has every output read) before any run.
        external = external_controller(args.fmu or [], args.system, ("passive", *controllers))
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from None
    made = not Path(args.out).exists()
    out = output_folder(args.out, "--out-dir")
    try:
        data = reproduce(out, args.step_size, processes=processes, sweep=not args.no_sweep, full_sweep=args.full_sweep,
                         progress=TaskProgress("reference sweeps"), controllers=controllers,
                         stage_progress=lambda stage: TaskProgress(f"{stage} runs"), targets_file=args.targets,
                         fmi_version=args.fmi_version, external=external)
    except BaseException:
        # Every file is written at the end: stopped before, the folder it made is empty; gone too.
        if made and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise
    columns = [(name, source) for name in controllers for source in ("reference", "cosim")]
    columns += [(external.label, "cosim")] if external is not None else []
    print(f"{'claim':<6}" + "".join(f"{_column(name, source, args.step_size):<34}" for name, source in columns))
    for i, first in enumerate(data["claims"][controllers[0]]["reference"]):
        print(f"{first['number']:<6}" + "".join(f"{_verdict(data['claims'][name][source][i]):<34}" for name, source in columns))
    print(f"numbers and criteria: {out / 'report.md'}")
    return EXIT_OK


def _column(controller: str, source: str, step_size: float) -> str:
    from cosim.system.controllers import law_name

    law = law_name(controller).split()[0]  # "thesis", "predictive"
    return f"{law}: reference" if source == "reference" else f"{law}: co-sim h = {step_size:g} s"


def _verdict(claim: dict) -> str:
    from cosim.analysis.claims import verdict

    return verdict(claim["number"], claim["holds"]).replace("not ", "NOT ")


def sweep_command(args: argparse.Namespace) -> int:
    from cosim.cli.progress import TaskProgress
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.checks import check_sweep
    from cosim.studies.executors import bundle_fmus
    from cosim.studies.grid import grid_study, invalid_runs, parse_grid, parse_seeds, write_grid
    from cosim.studies.sensitivity import sensitivity_study, write_sensitivity
    from cosim.studies.tasks import bundled_swaps
    from cosim.system.assignments import parse_fmu_swaps

    if needs_system_study(args):
        return system_step_sweep(args)
    if args.system is not None:
        return system_grid_sweep(args)
    if args.scenario is None:
        raise BadInput("sweep: give a scenario (undisturbed, drop, soft or random), or --system FILE")
    if args.outputs:
        raise BadInput("--outputs: the judged outputs of a step-size study of a --system or a --fmu swap; the hopper's own "
                       "studies judge its metrics (sweep.csv, sensitivity.csv)")
    coupling = args.coupling or "gauss-seidel"
    fmus = builtin_set(args.fmi_version)
    steps = args.step_sizes or [1e-3]
    if not args.grid and not args.terrain_seeds and len(steps) < 2:
        # One step and nothing else to vary would be a grid of one run: not a study.
        given = f"--step-sizes {' '.join(f'{h:g}' for h in steps)}" if args.step_sizes else "no --step-sizes"
        raise BadInput(f"sweep {args.scenario}: {given} and no --grid or --terrain-seeds: nothing to sweep; a step-size study "
                       f"needs two steps or more (for one run, hopper-cosim run {args.scenario} --step-size H)")
    assignments = tuple(args.set or [])
    try:
        # A swapped FMU travels with the bundle (and is part of its digest), as in robustness.
        swapped, swap_files = bundled_swaps({instance: path for instance, (path, _) in parse_fmu_swaps(args.fmu or []).items()})
        grid = parse_grid(args.grid or [])
        seeds = parse_seeds(args.terrain_seeds) if args.terrain_seeds else None
        # Every name and value, as run checks them, before the first of many runs starts.
        units = check_sweep(args.scenario, args.controller, grid, seeds, steps, coupling, assignments, sensors=args.sensors,
                            fmu_overrides=tuple(f"{i}={swap_files[n]}" for i, n in swapped), fmi_version=args.fmi_version)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    out = sweep_output_folder(args)
    bundle = bundle_fmus(fmus, swap_files)
    executor, journal = journaled_executor(args, out, {
        "scenario": args.scenario, "controller": args.controller, "grid": grid, "terrain_seeds": args.terrain_seeds,
        "step_sizes": steps, "coupling": coupling, "set": list(assignments), "sensors": args.sensors,
        "fmi_version": args.fmi_version, "fmus": bundle["digest"]}, bundle)
    started = time.perf_counter()
    with executor:
        executor.progress = TaskProgress("sweep")
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
        if not grid and not seeds and len(steps) >= 2:
            study = sensitivity_study(args.scenario, args.controller, steps, executor, coupling, assignments, args.sensors,
                                      args.fmi_version)
            files = write_sensitivity(study, out)
            print(f"{len(steps)} step sizes on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
            if study.get("sampled_reference"):
                print("the reference samples and holds this law at each step too: the errors are the co-simulation chain's alone")
            else:
                from cosim.studies.sensitivity import format_order

                print(f"observed order of convergence: {format_order(study, 'RMS CoM error')}")
            largest = study["largest_rejecting_step"]
            print(f"largest step that still rejects the disturbance ({study['criterion']}): "
                  + (f"{largest:g} s" if largest else "none of the steps"))
            failed = [r for r in study["rows"] if r.get("error")]
            invalid = []
        else:
            study = grid_study(args.scenario, args.controller, grid, seeds, steps, executor, coupling, assignments, args.sensors,
                               args.fmi_version, swapped)
            files = write_grid(study, out, units)
            failed = [r for r in study["rows"] if r["error"]]
            invalid = invalid_runs(study)
            print(f"{len(study['rows'])} runs on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
    journal.remove()  # the table holds every run now
    if invalid:
        print(f"hopper-cosim: warning: {len(invalid)} of {len(study['rows'])} runs ended in a physically invalid state "
              f"(columns *_s and physically_valid of sweep.csv; red crosses in sweep.png):", file=sys.stderr)
        for line in invalid:
            print(f"  {line}", file=sys.stderr)
    return report_failed_runs(failed, len(study["rows"]))
