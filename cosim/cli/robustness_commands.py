"""``robustness``: controllers over an uncertainty box of plant parameters and sensor errors."""

from __future__ import annotations

import argparse
import resource
import sys
import time

from cosim.cli.common import EXIT_FAILED, EXIT_OK, BadInput, loop_rule_of, output_folder

__all__ = ["robustness_command"]


def robustness_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import builtin_set
    from cosim.hopper.sensors import SENSORS_INSTANCE
    from cosim.hopper.systems import prepare_system
    from cosim.studies.checks import check_sweep
    from cosim.studies.executors import bundle_fmus
    from cosim.studies.robustness import format_summary, parse_vary, robustness_study, summarize, write_robustness
    from cosim.studies.tasks import bundled_swaps

    controllers = list(dict.fromkeys(args.controller or ["force", "predictive"]))
    scenarios = list(dict.fromkeys(args.scenario or ["undisturbed"]))
    assignments = tuple(args.set or [])
    # The shipped hopper's defaults; a --system keeps its own step and coupling unless given.
    step_size, coupling = args.step_size or 1e-3, args.coupling or "gauss-seidel"
    problems = []
    try:
        box = parse_vary(args.vary or [])
    except SystemDescriptionError as error:
        problems += error.problems
        box = {}
    if args.system is not None or args.outputs:
        return _system_robustness(args, box, problems)
    seeds, swaps, controllers = _checked_request(args, box, controllers, scenarios, problems)
    # The Sensors FMU goes in when asked for, or when a sensor error is varied or set.
    sensors = args.sensors or any(name.startswith(f"{SENSORS_INSTANCE}.") for name in [*box, *assignments])
    fmus, shipped = bundled_swaps({instance: path for instance, (path, _) in swaps.items()})
    stop_time = args.stop_time
    try:
        for controller in controllers:
            for scenario in scenarios:
                # Every name and both ends of every range, as run checks them, before the first run.
                check_sweep(scenario, controller, {name: [low, high] for name, (low, high) in box.items()}, seeds, [step_size],
                            coupling, assignments, sensors=sensors,
                            fmu_overrides=tuple(f"{i}={shipped[n]}" for i, n in fmus),
                            labels={name: f"--vary {name}={low:g}:{high:g}" for name, (low, high) in box.items()})
        if args.hops is not None:  # in nominal periods of the plant's --set values (the box's plant values aside)
            system = prepare_system(scenarios[0], controllers[0], assignments=list(assignments), sensors=sensors, hops=args.hops)
            stop_time = system.experiment.stop
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    out = output_folder(args.out, "--out-dir")
    if (out / "robustness.csv").exists() and not args.force:
        raise BadInput(f"--out-dir {args.out}: holds robustness.csv from an earlier study; give another folder, or --force to replace it")
    # An external controller travels with the bundle (and is part of its digest).
    bundle = bundle_fmus(builtin_set("2"), shipped)
    executor = _study_executor(bundle, args, "robustness")
    started = time.perf_counter()
    with executor:
        study = robustness_study(controllers, scenarios, box, executor, corners=not args.no_corners, samples=args.samples or 0,
                                 sampling=args.sampling, seed=args.seed, step_size=step_size, coupling=coupling,
                                 assignments=assignments, stop_time=stop_time, sensors=sensors, fmus=fmus, terrain_seeds=seeds)
        where = args.scheduler or f"{getattr(executor, 'processes', 1)} local process(es)"
    elapsed = time.perf_counter() - started
    summary = summarize(study)
    files = write_robustness(study, summary, out)
    for line in format_summary(study, summary):
        print(line)
    memory = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    print(f"{len(study['rows'])} runs on {where} ({elapsed:.1f} s, largest process {memory:.0f} MB); wrote {', '.join(map(str, files))}")
    failed = [r for r in study["rows"] if r["error"]]
    for row in failed:
        print(f"hopper-cosim: warning: run failed ({row['controller']}, {row['scenario']}, {row['case']} {row['index']}): "
              f"{row['error']}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK


def _system_robustness(args: argparse.Namespace, box: dict, problems: list[str]) -> int:
    """``robustness --system FILE``: the box over any system, judged by its outputs."""
    from cosim.cli.system_sweeps import system_robustness

    if args.system is None:
        problems.append("--outputs: the judged outputs of a robustness study of a --system; the hopper's own study judges its gait")
    if args.controller:
        problems.append("--controller: a --system names its own controller (swap it with --fmu controller=PATH)")
    if len(args.scenario or []) > 1 or args.terrain_seeds:
        problems.append("--scenario and --terrain-seeds: a --system study takes one scenario at most (it sets ground.scenario)")
    if not box:
        problems.append("--vary: give at least one range to vary, INST.VAR=LO:HI")
    if problems:
        raise BadInput("\n".join(dict.fromkeys(problems)))
    args.scenario = (args.scenario or [None])[0]
    return system_robustness(args, box)


def targets_command(args: argparse.Namespace) -> int:
    """``robustness-targets``: the targets table of controllers on the uncertain robot."""
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.builtin import builtin_set
    from cosim.studies.executors import bundle_fmus
    from cosim.studies.targets import STUDIES, run_targets, verdicts, write_targets
    from cosim.system.controllers import CONTROLLERS, law_name

    mine = bool(args.fmu or args.system)
    # The user's controller alone unless ours are asked for too: the table is hours of runs.
    controllers = list(dict.fromkeys(args.controller or ([] if mine else ["force", "adaptive"])))
    steps = list(dict.fromkeys(args.step_size or [1e-3, 4e-3]))
    problems = [f"--controller {name!r}: unknown; known: {', '.join(CONTROLLERS)}" for name in controllers if name not in CONTROLLERS]
    external, files = None, {}
    if mine and not problems:
        try:
            external, files = _target_entry(args, controllers)
        except SystemDescriptionError as error:
            problems += error.problems
    rows = set(range(1, len(STUDIES) + 1))
    if args.rows:
        try:
            rows = {int(v) for v in args.rows.split(",")}
        except ValueError:
            problems.append(f"--rows {args.rows!r}: expected a comma list of row numbers, e.g. 1,2,5")
        unknown = sorted(r for r in rows if not 1 <= r <= len(STUDIES))
        if unknown:
            problems.append(f"--rows {args.rows!r}: no row {unknown[0]}; rows are 1 to {len(STUDIES)}")
    if problems:
        raise BadInput("\n".join(problems))
    out = output_folder(args.out, "--out-dir")
    if (out / "targets.json").exists() and not args.force:
        raise BadInput(f"--out-dir {args.out}: holds targets.json from an earlier run; give another folder, or --force to replace it")
    studies = [s for s in STUDIES if s.row in rows]
    bundle = bundle_fmus(builtin_set("2"), files)
    executor = _study_executor(bundle, args, "targets")
    started = time.perf_counter()
    with executor:
        try:
            results = run_targets(controllers, steps, executor, out, studies,
                                  progress=lambda text: print(f"hopper-cosim: {text}", file=sys.stderr, flush=True),
                                  external=external)
        except SystemDescriptionError as error:
            raise BadInput("\n".join(error.problems)) from error
    entries = verdicts(results, studies)
    command = " ".join(["hopper-cosim robustness-targets", *(f"--controller {c}" for c in args.controller or []),
                        *(f"--step-size {h:g}" for h in args.step_size or []), *([f"--rows {args.rows}"] if args.rows else []),
                        *(f"--fmu {text}" for text in args.fmu or []), *([f"--system {args.system}"] if args.system else []),
                        f"--out-dir {args.out}"])
    files = write_targets(results, entries, out, {c: law_name(c) for c in results["controllers"]}, command)
    print((out / "targets.md").read_text())
    runs = sum(len(r) for r in results["studies"].values())
    print(f"{runs} runs ({time.perf_counter() - started:.0f} s); wrote {', '.join(map(str, files))} and each row's study under {out}")
    failed = sum(1 for r in results["studies"].values() for row in r if row.get("error"))
    return EXIT_FAILED if failed else EXIT_OK


def _target_entry(args: argparse.Namespace, controllers: list[str]):
    """The user's controller of ``robustness-targets --fmu/--system``, checked as ``reproduce``
    checks it, and the files it adds to the bundle: its swaps, and its system as an SSP (a TOML
    system packed with its FMUs, so that any worker runs it)."""
    from pathlib import Path

    from cosim.reproduction.external import external_controller
    from cosim.scratch import scratch_folder
    from cosim.studies.targets import TargetEntry
    from cosim.studies.tasks import bundled_swaps
    from cosim.system.ssp import export_ssp

    external = external_controller(args.fmu or [], args.system, tuple(controllers))
    swaps, files = bundled_swaps(dict(text.split("=", 1) for text in external.fmus))
    ssp = None
    if external.system is not None:
        from cosim.system.spec import load_system

        system = None if external.system.suffix.lower() == ".ssp" else load_system(external.system)
        ssp = external.system if system is None else export_ssp(
            system, scratch_folder("targets") / f"{Path(external.system).stem}.ssp", loop_rule=loop_rule_of(system))
        files[f"system-{ssp.name}"] = Path(ssp)
    return TargetEntry(external.label, swaps, f"system-{ssp.name}" if ssp else None, ssp), files


def _terrain_seeds(args: argparse.Namespace, scenarios: list[str], problems: list[str]):
    """The seeds of ``--terrain-seeds`` (None without it); its problems go to ``problems``."""
    from cosim.errors import SystemDescriptionError
    from cosim.studies.grid import parse_seeds

    seeds = None
    if args.terrain_seeds:
        try:
            seeds = parse_seeds(args.terrain_seeds)
        except SystemDescriptionError as error:
            problems += error.problems
        if any(s != "random" for s in scenarios):
            problems.append(f"--terrain-seeds needs --scenario random (random terrain), not {', '.join(s for s in scenarios if s != 'random')}")
    return seeds


def _checked_request(args: argparse.Namespace, box: dict, controllers: list[str], scenarios: list[str], problems: list[str]):
    """The terrain seeds, the FMU swaps and the controllers of a study of the shipped hopper,
    after every check of the words (``problems``: those found so far).

    Raises
    ------
    BadInput
        Listing every problem, once each.
    """
    from cosim.errors import SystemDescriptionError, did_you_mean
    from cosim.hopper.scenarios import check_scenario_name
    from cosim.studies.robustness import study_cases
    from cosim.system.assignments import parse_fmu_swaps
    from cosim.system.controllers import CONTROLLERS

    seeds = _terrain_seeds(args, scenarios, problems)
    if not args.vary and not args.terrain_seeds:
        problems.append("--vary: give at least one range to vary, INST.VAR=LO:HI (for example --vary plant.body_mass=9:11), "
                        "or --terrain-seeds FIRST..LAST")
    if args.no_corners and not args.samples and not (args.terrain_seeds and not args.vary):
        problems.append("--no-corners without --samples N: no case would run")
    if seeds is not None and box:
        try:
            study_cases(box, corners=not args.no_corners, samples=args.samples or 0, terrain_seeds=seeds)
        except SystemDescriptionError as error:
            problems += error.problems
    for name in controllers:
        if name not in CONTROLLERS:
            problems.append(f"--controller {name!r}: unknown{did_you_mean(name, CONTROLLERS)}; known: {', '.join(CONTROLLERS)}")
    for scenario in scenarios:
        try:
            check_scenario_name(scenario)
        except SystemDescriptionError as error:
            problems += [f"--scenario {scenario}: {p}" if not p.startswith("--") else p for p in error.problems]
    try:
        swaps = parse_fmu_swaps(args.fmu or [])
    except SystemDescriptionError as error:
        problems += error.problems
        swaps = {}
    if "controller" in swaps:  # the user's controller, in the shipped system of the one --controller (default force)
        controllers = controllers[:1] if args.controller else ["force"]
        if len(dict.fromkeys(args.controller or [])) > 1:
            problems.append(f"--fmu controller={swaps['controller'][0]} replaces the controller: give at most one --controller "
                            "(the shipped system it goes into; default force)")
    if problems:
        raise BadInput("\n".join(dict.fromkeys(problems)))
    return seeds, swaps, controllers


def _study_executor(bundle, args: argparse.Namespace, name: str):
    """The sweep executor of ``--processes`` or ``--scheduler`` for a study called ``name``:
    progress under that name, a lost run recorded as a failed row."""
    from cosim.cli.progress import TaskProgress
    from cosim.errors import SystemDescriptionError
    from cosim.studies.executors import make_executor
    from cosim.studies.tasks import lost_run

    try:
        executor = make_executor(bundle, args.scheduler, args.processes)
    except SystemDescriptionError as error:
        raise BadInput(str(error)) from None
    executor.progress = TaskProgress(name)
    executor.lost = lost_run
    return executor
