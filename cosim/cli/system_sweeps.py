"""``sweep --step-sizes`` of a system the monolithic reference does not describe: a system file
(TOML or SSP, ours or another tool's), or our hopper with a component swapped for an FMU of the
user's (``--fmu``). The reference is then the system itself at a finer step
(:mod:`cosim.studies.system_steps`)."""

from __future__ import annotations

import argparse
import sys
import time

from cosim.cli.common import EXIT_FAILED, EXIT_OK, BadInput, output_folder

__all__ = ["needs_system_study", "system_step_sweep"]


def needs_system_study(args: argparse.Namespace) -> bool:
    """Whether this sweep judges a system against itself at a finer step: a step-size study of
    a system file or with a swapped FMU (our reference runs only our own controllers)."""
    return (args.system is not None or bool(args.fmu)) and not args.grid and not args.terrain_seeds


def system_step_sweep(args: argparse.Namespace) -> int:
    """The step-size study of ``--system`` or of the hopper with ``--fmu`` swaps."""
    from cosim.cli.progress import TaskProgress
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import builtin_set
    from cosim.hopper.systems import prepare_system
    from cosim.studies.executors import bundle_fmus, make_executor
    from cosim.studies.journal import Journal
    from cosim.studies.system_runs import check_outputs, real_outputs, shippable
    from cosim.studies.system_steps import REFERENCE_DIVISOR, default_outputs, format_orders, system_step_study, write_system_steps
    from cosim.studies.tasks import lost_run

    steps = sorted(set(args.step_sizes or []))
    if len(steps) < 2:
        raise BadInput(f"--step-sizes: a step-size study needs at least two steps, got {len(steps)}; "
                       "for one run of a system use 'hopper-cosim run --system ...'")
    try:
        system = prepare_system(args.scenario, args.controller, args.system, coupling=args.coupling,
                                assignments=list(args.set or []), fmu_overrides=list(args.fmu or []), sensors=args.sensors,
                                fmi_version=args.fmi_version)
        available = real_outputs(system)
        outputs, why = (list(dict.fromkeys(args.outputs)), "as asked") if args.outputs else default_outputs(available)
        check_outputs(outputs, available)
        shipped, files = shippable(system)
        bundle = bundle_fmus(builtin_set(args.fmi_version), files)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    out = output_folder(args.out, "--out-dir")
    journal = Journal(out, {"system": args.system, "scenario": args.scenario, "controller": args.controller, "step_sizes": steps,
                            "coupling": system.experiment.coupling, "set": list(args.set or []), "fmu": list(args.fmu or []),
                            "sensors": args.sensors, "fmi_version": args.fmi_version,
                            "outputs": outputs, "fmus": bundle["digest"]})
    if Journal.exists_in(out) and not (args.resume or args.force):
        raise BadInput(f"--out-dir {args.out}: holds the journal of an interrupted sweep ({journal.finished_runs()} runs finished); "
                       f"--resume to run only the missing ones, or --force to start over")
    if (out / "sensitivity.csv").exists() and not (args.force or args.resume):
        raise BadInput(f"--out-dir {args.out}: holds sensitivity.csv from an earlier sweep; give another folder, or --force to replace it")
    try:
        journal.start(resume=args.resume)
        executor = make_executor(bundle, args.scheduler, args.processes, args.retries)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from None
    executor.journal, executor.lost = journal, lost_run
    print(f"judged outputs ({why if args.outputs else 'the default: ' + why}; --outputs INST.VAR ... to choose): {', '.join(outputs)}")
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
