"""``sweep`` and ``reproduce``: many runs, on local processes or a Dask cluster."""

from __future__ import annotations

import argparse
import sys
import time

from cosim.cli.common import EXIT_FAILED, EXIT_OK, BadInput, output_folder

__all__ = ["sweep_command", "reproduce_command"]


def reproduce_command(args: argparse.Namespace) -> int:
    from cosim.reproduction.study import reproduce

    out = output_folder(args.out, "--out-dir")
    data = reproduce(out, args.step_size, sweep=not args.no_sweep, full_sweep=args.full_sweep)
    claims = data["claims"]["reference"]
    for claim in claims:
        print(f"claim {claim['number']}: {'reproduced' if claim['holds'] else 'NOT reproduced'}  ({claim['measured']})")
    print(f"see {out / 'report.md'}")
    return EXIT_OK


def sweep_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import resolve_builtin
    from cosim.studies.executors import bundle_fmus, make_executor
    from cosim.studies.grid import grid_study, parse_grid, parse_seeds, write_grid
    from cosim.studies.sensitivity import sensitivity_study, write_sensitivity

    out = output_folder(args.out, "--out-dir")
    try:
        grid = parse_grid(args.grid or [])
        seeds = parse_seeds(args.terrain_seeds) if args.terrain_seeds else None
        steps = args.step_sizes or [1e-3]
        from cosim.system.presets import prepare_system

        prepare_system(args.scenario, args.controller, step_size=steps[0], assignments=args.set or [])  # check early
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    from fmus.build import FMUS

    fmus = [resolve_builtin(f"builtin:{spec.model_name}") for spec in FMUS]
    started = time.perf_counter()
    with make_executor(bundle_fmus(fmus), args.scheduler, args.processes) as executor:
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
        if not grid and not seeds and len(steps) >= 2:
            study = sensitivity_study(args.scenario, args.controller, steps, executor, args.coupling, tuple(args.set or []))
            files = write_sensitivity(study, out)
            print(f"{len(steps)} step sizes on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
            print(f"observed order of convergence: {study['order_rms']:.2f} (RMS CoM error), {study['order_max']:.2f} (max)")
            largest = study["largest_rejecting_step"]
            print(f"largest step that still rejects the disturbance ({study['criterion']}): "
                  + (f"{largest:g} s" if largest else "none of the steps"))
            failed = [r for r in study["rows"] if r.get("error")]
        else:
            study = grid_study(args.scenario, args.controller, grid, seeds, steps, executor, args.coupling,
                               tuple(args.set or []))
            files = write_grid(study, out)
            failed = [r for r in study["rows"] if r["error"]]
            print(f"{len(study['rows'])} runs on {where} ({time.perf_counter() - started:.1f} s); wrote {', '.join(map(str, files))}")
    for row in failed:
        print(f"hopper-cosim: warning: run failed: {row['error']}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK
