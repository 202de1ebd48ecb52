"""``build``, ``validate``, ``host-check`` and ``export-ssp``: making, checking and handing over FMUs."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cosim.cli.common import EXIT_FAILED, EXIT_OK, BadInput

__all__ = ["build_command", "validate_command", "host_check_command", "export_ssp_command"]


def build_command(args: argparse.Namespace) -> int:
    from fmus.build import build_fmus, default_build_dir

    out = Path(args.out) if args.out else default_build_dir()
    started = time.perf_counter()
    paths = build_fmus(out, only_stale=not args.force)
    for path in paths:
        print(path)
    print(f"{len(paths)} FMUs in {out} ({time.perf_counter() - started:.2f} s)")
    return EXIT_OK


def validate_command(args: argparse.Namespace) -> int:
    from cosim.fmi.conformance import validate_fmu_file

    failed = False
    for name in args.fmu:
        problems = validate_fmu_file(Path(name))
        if problems:
            failed = True
            for problem in problems:
                print(f"{name}: {problem}")
        else:
            print(f"{name}: no problems")
    return EXIT_FAILED if failed else EXIT_OK


def export_ssp_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.system.presets import prepare_system
    from cosim.system.ssp import export_ssp

    try:
        system = prepare_system(args.scenario, args.controller, args.system, args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [])
        path = export_ssp(system, args.output)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    print(f"wrote {path}")
    return EXIT_OK


def host_check_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.hosting import check_native_host, is_missing_python_symbol, native_host_hint

    status = EXIT_OK
    hint = False
    for name in args.fmu:
        try:
            check = check_native_host(Path(name))
        except (RuntimeError, SystemDescriptionError) as error:
            print(f"{name}: cannot check: {error}")
            status = EXIT_FAILED
            continue
        if check.loads:
            print(f"{name}: loads in a native host")
            continue
        print(f"{name}: fails in a native host: {check.plain}")
        if is_missing_python_symbol(check.plain):
            hint = True
            print(f"{name}: with libpython preloaded: {'loads' if check.loads_with_preload else check.preloaded}")
        if not check.loads_with_preload:
            status = EXIT_FAILED
    if hint:
        print(f"hint: {native_host_hint()}")
    return status
