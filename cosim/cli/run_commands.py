"""``run``, ``reference`` and ``scenarios``: one system or one reference case, to CSV or a summary."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from cosim.cli.common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_WARNED, BadInput, output_file
from cosim.result import RESULT_FORMATS
from cosim.result_stream import incomplete_name

__all__ = ["run_command", "reference_command", "scenarios_command"]

def reference_command(args: argparse.Namespace) -> int:
    from cosim.analysis.cases import reference_case
    from cosim.analysis.reference import ReferenceOptions, simulate_reference
    from cosim.cli.summaries import format_summary

    output = output_file(args.output, formats=RESULT_FORMATS)
    try:
        case = reference_case(args.scenario, args.controller, args.set or [])
    except ValueError as error:
        raise BadInput(str(error)) from error
    stop = args.stop_time if args.stop_time is not None else 3.0 * case.nominal.period
    started = time.perf_counter()
    result = simulate_reference(case.plant, case.schedule, case.controller, stop, ReferenceOptions(controller_period=args.step_size))
    elapsed = time.perf_counter() - started
    path = result.save(output)
    print(f"wrote {path} ({len(result.time)} rows, {elapsed:.2f} s)")
    print(format_summary([(f"{case.scenario}/{case.controller_kind}", case, result)]))
    return EXIT_OK


def run_command(args: argparse.Namespace) -> int:
    from cosim.analysis.physical import physical_warnings
    from cosim.cli.progress import ProgressBar
    from cosim.engine.master import Master
    from cosim.errors import StepFailedError, SystemDescriptionError
    from cosim.hopper.systems import prepare_system

    output = output_file(args.output, formats=RESULT_FORMATS)
    try:
        system = prepare_system(args.scenario, args.controller, args.system, args.step_size, args.stop_time,
                                args.coupling, args.set or [], args.fmu or [], tolerance=args.tolerance, isolate=tuple(args.isolate), sensors=args.sensors, hops=args.hops,
                                order=args.order, fmi_version=args.fmi_version)
        every = _output_every(args.output_interval, system.experiment.step)
        writing = _ResultWriting(output, every)
        master = Master(system, step_timeout=args.step_timeout, discard_retries=args.discard_retries,
                        stop_on_warning=args.stop_on_warning, error_estimate=args.error_estimate,
                        step_control=_step_control(args), stream=writing.stream)
    except SystemDescriptionError as error:
        raise BadInput("\n".join(error.problems)) from error
    try:
        _check_size(master, output, every, args)
    except BadInput:
        master.close()
        raise
    for warning in master.warnings:
        print(f"hopper-cosim: warning: {warning}", file=sys.stderr)
    printed = len(master.warnings)
    incomplete = incomplete_name(output)
    bar = ProgressBar(f"{args.scenario or 'run'}", span=(master.start, master.stop))
    started = time.perf_counter()
    # Ctrl-C only raises a flag; the run stops between two steps. Raised inside an FMU's own
    # Python code the interrupt would turn into an fmi2Fatal of that FMU instead.
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))

    def progress(fraction: float) -> None:
        if interrupted:
            raise KeyboardInterrupt
        bar(fraction)

    from cosim.engine.stepping.timeout import set_hang_handler

    # A native FMU hung in this process ends it (nothing can interrupt it): the samples so far first.
    set_hang_handler(lambda error: writing.keep_partial(master.result(), incomplete))
    try:
        result = master.run(progress=progress)
    except StepFailedError as error:
        bar.close()
        if error.refusal() is not None:
            raise BadInput(error.refusal()) from error
        writing.keep_partial(error.result, incomplete)
        print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        bar.close()
        writing.keep_partial(master.result(), incomplete)
        print("hopper-cosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, previous)
        set_hang_handler(None)
    bar.close()
    elapsed = time.perf_counter() - started
    # The run's warnings go with its result (npz and mat files keep them; the Python API has
    # them in result.metadata["warnings"]); the system's own were printed before the run.
    physical = writing.watch.warnings() if writing.streamed else physical_warnings(result)
    warned = result.metadata.get("warnings", [])[printed:] + physical
    result.metadata["warnings"] = result.metadata.get("warnings", []) + physical
    path, rows = writing.finish(result)
    simulated = master.time - master.start  # to the stop time, or to where an FMU ended the run
    print(f"wrote {path} ({rows} rows, {simulated / elapsed:.1f} x real time, {elapsed:.2f} s)")
    if "iterations" in result.metadata:
        iterations = result.metadata["iterations"]
        print(f"iterative coupling: {len(master.loops)} algebraic loop(s), {sum(iterations) / max(1, len(iterations)):.2f} "
              f"iterations per step on average, {max(iterations, default=0)} at most")
    if "macro_multiples" in result.metadata:
        print(f"step control: {len(result.metadata['macro_multiples'])} macro steps, "
              f"{len(result.metadata['rejected_steps'])} rejected, the longest {max(result.metadata['macro_multiples'], default=1)} steps")
    ended = result.metadata.get("terminated_by")
    if ended:
        print(f"hopper-cosim: note: {ended['instance']} asked to end the simulation; the run ends at "
              f"t = {ended['time']!r} s, the last point every component completed", file=sys.stderr)
    for warning in warned:
        print(f"hopper-cosim: warning: {warning}", file=sys.stderr)
    if args.strict and (warned or printed):
        print(f"hopper-cosim: {len(warned) + printed} warning(s) under --strict; exit code {EXIT_WARNED}", file=sys.stderr)
        return EXIT_WARNED
    return EXIT_OK


def _step_control(args):
    if args.step_control is None:
        return None
    from cosim.engine.coupling.step_control import StepControl

    return StepControl(args.step_control, args.step_max_multiple)


class _ResultWriting:
    """How a run's samples reach ``output``: streamed as they are made (CSV and ``.npz``, no
    String or Binary outputs: :mod:`cosim.result_stream`), with the physical checks watching the
    rows go by; else kept and written at the end. ``every``: the output interval in steps."""

    def __init__(self, output: Path, every: int) -> None:
        self.output, self.every = output, every
        self.written = None  # the ResultStream, once the run's columns are known
        self.watch = None

    @property
    def streamed(self) -> bool:
        return self.written is not None

    def stream(self, names: list[str], texts: bool):
        """The Master's ``stream``: a sink for the rows, or None to keep them."""
        from cosim.analysis.physical import PhysicalWatch
        from cosim.result_stream import STREAMED_FORMATS, open_stream

        if texts or self.output.suffix.lower() not in STREAMED_FORMATS:
            return None
        self.written, self.watch = open_stream(self.output, names, self.every), PhysicalWatch(names)

        def sink(block) -> None:
            self.watch.feed(block)
            self.written.write(block)
        return sink

    def finish(self, result) -> tuple[Path, int]:
        """Write the whole result; its path and rows."""
        if self.streamed:
            return self.written.finish(True, result.metadata.get("warnings", [])), self.written.rows
        if self.every > 1:
            result = result.every(self.every)
        return result.save(self.output), len(result.time)

    def keep_partial(self, result, path: Path) -> None:
        """Write the samples of a run that stopped early, marked incomplete, beside the output."""
        if self.streamed:
            last = self.written.last_time
            written = self.written.finish(False, result.metadata.get("warnings", []))
            if last is None:
                written.unlink(missing_ok=True)  # no sample: nothing to keep, as without streaming
                return
            print(f"hopper-cosim: samples up to t = {last!r} s kept in {written} (marked incomplete)", file=sys.stderr)
            return
        if len(result.time):
            if self.every > 1:
                result = result.every(self.every)
            result.complete = False
            result.save(path)
            print(f"hopper-cosim: samples up to t = {float(result.time[-1])!r} s kept in {path} (marked incomplete)", file=sys.stderr)


# About what one sample of one column takes in a result file [bytes]: a CSV cell is some 11
# characters (measured on the shipped runs), a binary one 8.
_CELL_BYTES = {".csv": 12, ".npz": 8, ".mat": 8}
LARGEST_OUTPUT = 1e9
"""Bytes of a result file past which ``run`` asks for ``--force`` or ``--output-interval``."""


def _output_every(interval: float | None, step: float) -> int:
    """The output interval in communication steps (1 without one)."""
    if interval is None:
        return 1
    ratio = interval / step
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise BadInput(f"--output-interval {interval:g}: must be a whole number of communication steps of {step:g} s")
    return int(round(ratio))


def _check_size(master, output: Path, every: int, args: argparse.Namespace) -> None:
    """Refuse, before it starts, a run whose result file would pass :data:`LARGEST_OUTPUT`,
    unless ``--force``."""
    from cosim.engine.stepping.ports import TEXT_TYPES

    columns = 1 + sum(1 for component in master.components.values() for v in component.variables.values()
                      if v.causality == "output" and v.type not in TEXT_TYPES and v.type != "Clock")
    rows = master.steps // every + 2
    size = rows * columns * _CELL_BYTES[output.suffix.lower()]
    if size > LARGEST_OUTPUT and not args.force:
        raise BadInput(f"--output {output}: this run would write about {size / 1e9:.3g} GB ({rows:,} rows of {columns} columns, "
                       f"{master.stop - master.start:g} s at {master.step_size:g} s); give --output-interval SECONDS to write "
                       f"fewer samples, or --force to write them all")


def scenarios_command(args: argparse.Namespace) -> int:
    from cosim.analysis.cases import CONTROLLERS, reference_case
    from cosim.analysis.reference import simulate_reference
    from cosim.cli.summaries import format_summary
    from ground import SCENARIOS

    rows = []
    for name in SCENARIOS:
        for kind in CONTROLLERS:
            case = reference_case(name, kind, args.set or [])
            result = simulate_reference(case.plant, case.schedule, case.controller, 3.0 * case.nominal.period)
            rows.append((f"{name}/{kind}", case, result))
    print(format_summary(rows))
    return EXIT_OK
