"""The compiled pass: Gauss-Seidel and Jacobi, single- and multi-rate, stepped from C, blocks of
base steps per call.

The C code (:mod:`cosim.engine.stepping.native`) makes the same sets, doSteps, gets, finite
checks and recording as :func:`cosim.engine.stepping.general.iterate`, in the same order and
with the same arithmetic, through the FMUs' own entry points. Here: when it applies (and why
not, when it does not), and how its reports become the Python pass's warnings, errors and state.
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


def compiled_pass(master) -> tuple[CompiledPass | None, str | None]:
    """The compiled pass for ``master``'s system, or None and the reason it does not apply."""
    if master.step_timeout:
        return None, "a per-step time limit (only the Python pass can interrupt a doStep)"
    if master.discard_retries:
        return None, "discard retries (the Python pass saves every component's state at each step)"
    declared = [spec.name for spec in master.system.components]
    ports = master.ports
    texts = [name for name in declared if ports[name].texts]
    if texts:
        return None, f"String or Binary outputs of {', '.join(texts)} (read from Python at every point)"
    calls = [ports[name].component.native_calls(ports[name].outputs, ports[name].inputs) for name in declared]
    if any(call is None for call in calls):
        without = [name for name, call in zip(declared, calls) if call is None]
        return None, (f"no raw FMI entry points for {', '.join(without)} (not an FMU this master loaded, or "
                      "FMI 3 arrays or 64-bit integers exchanged)")
    library = native.load()
    if library is None:
        return None, f"no compiled pass on this machine ({native.unavailable_reason()})"
    kinds = [[TYPE_GROUPS[ports[name].component.variables[v].type] for v in ports[name].outputs] for name in declared]
    sources = [[(declared.index(instance), index, factor, offset, scaled)
                for instance, index, factor, offset, scaled in ports[name].sources] for name in declared]
    jacobi = master.coupling == "jacobi"
    order = list(range(len(declared))) if jacobi else [declared.index(name) for name in master.order]
    return CompiledPass(library, calls, kinds, sources, order, jacobi, [ports[name].multiple for name in declared],
                        [ports[name].steps_at_end for name in declared]), None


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
        _take_state(master, declared)
        if report.code == WARNING:  # recorded after the step it happened in, in order
            order = _stepping_order(master, declared)
            for index, begin in sorted(compiled.warned(), key=lambda warned: order.index(declared[warned[0]])):
                name = declared[index]
                record_warning(master.warnings, master.stop_on_warning, name, ports[name], master.time_at(begin))


def _take_state(master, declared: list[str]) -> None:
    """The Python pass's run state from the compiled pass's: published and pending outputs,
    each component's last step end and its clock."""
    compiled, ports = master.compiled, master.ports
    master.pending.clear()
    for index, name in enumerate(declared):
        master.published[name] = compiled.published(index)
        pending = compiled.pending(index)
        if pending is not None:
            master.pending[name] = pending
        ports[name].last_end = compiled.last_end(index)
        ports[name].component.stepped_natively(master.time_at(ports[name].last_end))


def _stepping_order(master, declared: list[str]) -> list[str]:
    """The order the pass steps components in: Gauss-Seidel's, or the declaration for Jacobi."""
    return declared if master.coupling == "jacobi" else master.order


def _raise_failure(master, report, declared: list[str]) -> None:
    """Raise what the Python pass raises for the failure ``report`` describes, leaving the
    components and published values as it leaves them: inside step ``master.index``, the
    components due before the failing one have stepped (and published, with Gauss-Seidel),
    the others have not."""
    compiled, ports = master.compiled, master.ports
    failing = declared[report.component]
    call = CALL_NAMES[report.call]
    last_row, column = master.recorder.last_row(), 1
    _take_state(master, declared)
    for index, name in enumerate(declared):
        width = len(ports[name].outputs)
        # Jacobi publishes none until all stepped; the failing component's own outputs may be
        # half read. Both keep what the last row recorded.
        if compiled.jacobi or name == failing:
            master.published[name] = compiled.typed(index, last_row[column:column + width].tolist())
        column += width
    # The failing component's clock moved on if its doStep itself went through.
    moved = report.code != TERMINATE and (report.code != FAILED or call == "get")
    ports[failing].component.stepped_natively(master.time_at(report.end if moved else report.begin))
    port = ports[failing]
    if report.code == FAILED:
        raise port.component.call_failed(call, report.status)
    if report.code == TERMINATE:
        raise port.component.termination_requested(report.status)
    start = master.time_at(report.begin)
    if report.code == NON_FINITE:
        fail_non_finite(failing, port, start, compiled.published(report.component) if report.end == master.index + 1
                        else compiled.pending_values(report.component))
    record_warning(master.warnings, master.stop_on_warning, failing, port, start)  # with stop_on_warning: raises
    raise AssertionError(f"the compiled pass stopped with code {report.code} and no failure")
