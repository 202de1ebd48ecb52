"""The compiled pass: single-rate Gauss-Seidel and Jacobi stepped from C, blocks of base steps per call.

The C code (:mod:`cosim.engine.stepping.native`) makes the same sets, doSteps, gets, finite
checks and recording as :func:`cosim.engine.stepping.single_rate.hoisted_pass`, in the same
order and with the same arithmetic, through the FMUs' own entry points. Here: when it applies,
and how its reports become the Python pass's warnings, errors and state.
"""

from __future__ import annotations

from cosim.engine.stepping import native
from cosim.engine.stepping.native.gauss_seidel import CALL_NAMES, DONE, FAILED, NON_FINITE, TERMINATE, WARNING, CompiledPass
from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.system.wiring import TYPE_GROUPS

__all__ = ["COMPILED_BLOCK", "compiled_pass", "run_compiled"]

# Base steps per compiled call (about 15 ms of the force-controlled hopper): Python gets control
# back often enough for a progress bar and for Ctrl-C (which C code never sees), rarely enough
# to cost nothing measurable.
COMPILED_BLOCK = 512


def compiled_pass(master):
    """The compiled pass for ``master``'s system, or None where it does not apply (the reasons:
    multi-rate, a step timeout or discard retries, String or Binary outputs, a component
    without raw FMI entry points or exchanging 64-bit integers, no C compiler)."""
    single_rate = all(port.multiple == 1 for port in master.ports.values())
    if not single_rate or master.step_timeout or master.discard_retries or any(port.texts for port in master.ports.values()):
        return None  # text outputs are read from Python at every point
    declared = [spec.name for spec in master.system.components]
    ports = master.ports
    calls = [ports[name].component.native_calls(ports[name].outputs, ports[name].inputs) for name in declared]
    if any(call is None for call in calls):
        return None
    library = native.load()
    if library is None:
        return None
    kinds = [[TYPE_GROUPS[ports[name].component.variables[v].type] for v in ports[name].outputs] for name in declared]
    sources = [[(declared.index(instance), index, factor, offset, scaled)
                for instance, index, factor, offset, scaled in ports[name].sources] for name in declared]
    jacobi = master.coupling == "jacobi"
    order = list(range(len(declared))) if jacobi else [declared.index(name) for name in master.order]
    return CompiledPass(library, calls, kinds, sources, order, jacobi)


def run_compiled(master, count: int) -> None:
    """``count`` base steps with the compiled pass; failures and warnings as in the Python pass."""
    compiled, recorder, ports = master.compiled, master.recorder, master.ports
    declared = [spec.name for spec in master.system.components]
    for index, name in enumerate(declared):
        compiled.publish(index, master.published[name])
    while count > 0:
        report = compiled.run(master.start, master.step_size, master.stop, master.steps, master.index, count,
                              master.stop_on_warning, recorder.reserve(count))
        master.index += report.steps
        recorder.filled += report.steps
        count -= report.steps
        if report.code not in (DONE, WARNING) or (report.code == WARNING and master.stop_on_warning):
            _raise_failure(master, report, declared)
        for index, name in enumerate(declared):
            master.published[name] = compiled.published(index)
            ports[name].last_end = master.index
            ports[name].component.stepped_natively(master.time)
        if report.code == WARNING:  # recorded after the step it happened in, in order
            start = master.start + (master.index - 1) * master.step_size
            for name in sorted((declared[i] for i in compiled.warned()), key=_stepping_order(master, declared).index):
                record_warning(master.warnings, master.stop_on_warning, name, ports[name], start)


def _stepping_order(master, declared: list[str]) -> list[str]:
    """The order the pass steps components in: Gauss-Seidel's, or the declaration for Jacobi."""
    return declared if master.coupling == "jacobi" else master.order


def _raise_failure(master, report, declared: list[str]) -> None:
    """Raise what the Python pass raises for the failure ``report`` describes, leaving the
    components and published values as it leaves them: inside step ``master.index``, the
    components before the failing one have stepped and published, the others have not."""
    compiled, ports = master.compiled, master.ports
    start, end = master.start + master.index * master.step_size, master.time_at(master.index + 1)
    failing = declared[report.component]
    call = CALL_NAMES[report.call]
    last_row, column = master.recorder.last_row(), 1
    order = _stepping_order(master, declared)
    for index, name in enumerate(declared):
        width = len(ports[name].outputs)
        stepped = order.index(name) < order.index(failing)
        # Gauss-Seidel publishes each component as it steps; Jacobi publishes none until all did.
        master.published[name] = (compiled.published(index) if stepped and not compiled.jacobi
                                  else compiled.typed(index, last_row[column:column + width].tolist()))
        column += width
        # The failing component's clock moved on if its doStep itself went through.
        moved = stepped or (name == failing and report.code != TERMINATE and (report.code != FAILED or call == "get"))
        ports[name].component.stepped_natively(end if moved else start)
        if stepped:
            ports[name].last_end = master.index + 1
    port = ports[failing]
    if report.code == FAILED:
        raise port.component.call_failed(call, report.status)
    if report.code == TERMINATE:
        raise port.component.termination_requested(report.status)
    if report.code == NON_FINITE:
        fail_non_finite(failing, port, start, compiled.published(report.component))
    record_warning(master.warnings, master.stop_on_warning, failing, port, start)  # with stop_on_warning: raises
    raise AssertionError(f"the compiled pass stopped with code {report.code} and no failure")
