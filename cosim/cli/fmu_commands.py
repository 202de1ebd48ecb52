"""``build``, ``validate``, ``host-check`` and ``export-ssp``: making, checking and handing over FMUs."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cosim.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, BadInput, loop_rule_of, output_file, output_folder

__all__ = ["build_command", "validate_command", "host_check_command", "export_ssp_command", "export_fmu_command",
           "template_command"]

# What ``template`` writes: the sources of a component of the user's, to edit and build.
TEMPLATES = {"c-controller": ("c_controller", "a controller FMU in plain C (FMI 2.0): hold_controller.c, "
                                              "modelDescription.xml and build.sh, which makes HoldControllerC.fmu")}


def template_command(args: argparse.Namespace) -> int:
    """``template KIND --out-dir DIR``: copy a template's files into DIR, none overwritten
    without ``--force``."""
    import shutil

    from fmus.packaging.specs import FMUS_DIR

    source = FMUS_DIR / "templates" / TEMPLATES[args.kind][0]
    files = sorted(p for p in source.iterdir() if p.is_file())
    out = output_folder(args.out, "--out-dir")
    taken = [p.name for p in files if (out / p.name).exists()]
    if taken and not args.force:
        raise BadInput(f"--out-dir {args.out}: already holds {', '.join(taken)}; give another folder, or --force to replace them")
    for path in files:
        shutil.copyfile(path, out / path.name)
        print(out / path.name)
    print(f"edit the law in {out / 'hold_controller.c'} (control_law), then: sh {out / 'build.sh'}")
    return EXIT_OK


def build_command(args: argparse.Namespace) -> int:
    from fmus.packaging import build_fmus
    from fmus.packaging.self_contained import SelfContainedError

    out = output_folder(args.out, "--out-dir").resolve()
    started = time.perf_counter()
    try:
        paths = build_fmus(out, only_stale=not args.force, fmi_version=args.fmi_version, self_contained=args.self_contained)
    except SelfContainedError as error:
        raise BadInput(f"--self-contained: {error}") from error
    if args.print_dir:
        print(out)
        return EXIT_OK
    for path in paths:
        print(path)
    print(f"{len(paths)} FMUs in {out} ({time.perf_counter() - started:.2f} s)")
    return EXIT_OK


def _fmu_files(names: list[str]) -> tuple[list[str], list[str]]:
    """The FMU files ``names`` give (a folder gives every ``.fmu`` in it), and the names that
    give none, each reported on standard error."""
    files, missing = [], []
    for name in names:
        path = Path(name)
        if path.is_dir():
            inside = sorted(str(p) for p in path.glob("*.fmu"))
            files += inside
            if not inside:
                missing.append(name)
                print(f"hopper-cosim: error: {name}: a folder with no .fmu file in it", file=sys.stderr)
        elif path.is_file():
            files.append(name)
        else:
            missing.append(name)
            print(f"hopper-cosim: error: {name}: no such file", file=sys.stderr)
    return files, missing


def validate_command(args: argparse.Namespace) -> int:
    """Every FMU's findings; exit 2 if a name is not an FMU, else 1 if one has an error, else 0
    (warnings included: what hosts accept and the standard only asks for)."""
    from cosim.fmi.conformance import ERROR, NOT_AN_FMU, WARNING, check_fmu_file

    kinds = set()
    files, missing = _fmu_files(args.fmu)
    for name in files:
        findings = check_fmu_file(Path(name))
        kinds |= {finding.kind for finding in findings}
        for finding in findings:
            stream = sys.stderr if finding.kind == NOT_AN_FMU else sys.stdout
            print(f"{name}: {finding}", file=stream)
        if not findings:
            print(f"{name}: no problems")
        elif all(finding.kind == WARNING for finding in findings):
            print(f"{name}: no errors; {len(findings)} warning(s): hosts run it as it is")
    if missing or NOT_AN_FMU in kinds:
        return EXIT_BAD_INPUT
    return EXIT_FAILED if ERROR in kinds else EXIT_OK


def _system_file(args: argparse.Namespace) -> str | None:
    """An export's system file, given as its argument or as ``--system`` (as ``run`` takes it).

    Raises
    ------
    BadInput
        When both name a file, and not the same one.
    """
    if args.system and args.system_option and args.system != args.system_option:
        raise BadInput(f"--system {args.system_option} and the system argument {args.system}: give one system file")
    return args.system or args.system_option


def export_ssp_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.hopper.systems import prepare_system
    from cosim.system.ssp import export_ssp
    from fmus.packaging.self_contained import SelfContainedError

    output = output_file(args.output)
    try:
        system = prepare_system(args.scenario, args.controller, _system_file(args), args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [], tolerance=args.tolerance, isolate=tuple(args.isolate), sensors=args.sensors, hops=args.hops,
                                order=args.order, fmi_version=args.fmi_version)
        path = export_ssp(system, output, self_contained=args.self_contained, loop_rule=loop_rule_of(system))
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    except SelfContainedError as error:
        raise BadInput(f"--self-contained: {error}") from error
    print(f"wrote {path}")
    if any(spec.start for spec in system.components):
        from cosim.system.ssp import PARAMETER_SET

        print(f"hopper-cosim: note: the case's start values are the SSP's parameter set {PARAMETER_SET!r}; an importer that "
              f"applies a set only by name must be given it (ecos: --parameterSet {PARAMETER_SET}), or it runs every "
              "component at its FMU's defaults", file=sys.stderr)
    return EXIT_OK


def export_fmu_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.hopper.fmu_export import export_fmu
    from cosim.hopper.systems import prepare_system
    from fmus.packaging.self_contained import SelfContainedError

    output = output_file(args.output)
    try:
        system = prepare_system(args.scenario, args.controller, _system_file(args), args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [], tolerance=args.tolerance, isolate=tuple(args.isolate), sensors=args.sensors, hops=args.hops,
                                order=args.order, fmi_version=args.fmi_version)
        loop_rule_of(system)  # an unknown coupling is refused, not noted as one the container replaces
        path, notes = export_fmu(system, output, self_contained=args.self_contained)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    except SelfContainedError as error:
        raise BadInput(f"--self-contained: {error}") from error
    for note in notes:
        print(f"hopper-cosim: note: {note}", file=sys.stderr)
    from fmpy import read_model_description

    version = read_model_description(str(path), validate=False).fmiVersion
    print(f"wrote {path} (one FMI {version} co-simulation FMU: {', '.join(c.name for c in system.components)} inside)")
    return EXIT_OK


def host_check_command(args: argparse.Namespace) -> int:
    from cosim.errors import SystemDescriptionError
    from cosim.fmi.hosting import check_native_host, is_missing_python_symbol, native_host_hint

    status = EXIT_OK
    hint = False
    files, missing = _fmu_files(args.fmu)
    for name in files:
        try:
            check = check_native_host(Path(name))
        except (RuntimeError, SystemDescriptionError) as error:
            print(f"{name}: cannot check: {error}")
            status = EXIT_FAILED
            continue
        if check.steps:
            print(f"{name}: loads and steps in a native host (bare environment)")
            continue
        status = EXIT_FAILED
        print(f"{name}: fails in a native host (bare environment): {check.outcome}")
        for line in check.log[-5:]:
            print(f"{name}:   logged: {line}")
        if is_missing_python_symbol(check.outcome):
            hint = True
            print(f"{name}: with libpython preloaded: {'steps' if check.steps_with_preload else check.preloaded}")
    if hint:
        print(f"hint: {native_host_hint()}")
    return EXIT_BAD_INPUT if missing else status
