"""The compiled executor: Gauss-Seidel and Jacobi, single- and multi-rate, stepped from C, blocks
of base steps per call.

The C code (:mod:`cosim.engine.stepping.native`) makes the same sets, doSteps, gets, finite
checks and recording as the couplings' :meth:`~cosim.engine.coupling.base.Coupling.step`, in the
same order and with the same arithmetic, through the FMUs' own entry points. Here: when it
applies (and why not, when it does not), and how its reports become the Python executor's
warnings, errors and state.
"""

from __future__ import annotations

from cosim.engine.stepping import native
from cosim.engine.stepping.calls import do_step
from cosim.engine.stepping.native.gauss_seidel import CALL_NAMES, DONE, FAILED, NON_FINITE, TERMINATE, WARNING, CompiledPass
from cosim.engine.stepping.outcomes import fail_non_finite, record_warning
from cosim.engine.stepping.state import Executor, RunState
from cosim.errors import TerminationRequested
from cosim.fmi.component import reached
from cosim.system.wiring import TYPE_GROUPS

__all__ = ["COMPILED_BLOCK", "CompiledExecutor", "compiled_executor"]

# Base steps per compiled call (about 15 ms of the force-controlled hopper): Python gets control
# back often enough for a progress bar and for Ctrl-C (which C code never sees), rarely enough
# to cost nothing measurable.
COMPILED_BLOCK = 512


def compiled_executor(state: RunState, settled: dict[str, list], coupling) -> tuple[CompiledExecutor | None, str | None]:
    """The compiled executor of ``coupling`` for ``state``'s system, or None and the reason it
    does not apply (a coupling it has no loop for is refused by name).

    ``settled`` holds, per component, the input values the Master wrote while settling the
    start values: the compiled executor counts them as what the FMUs hold.
    """
    if coupling.compiled_scheme not in ("gauss-seidel", "jacobi"):
        return None, coupling.python_reason or f"the {coupling.name} coupling has no compiled executor"
    declared = state.declared
    ports = state.ports
    texts = [name for name in declared if ports[name].texts]
    if texts:
        return None, f"String or Binary outputs of {', '.join(texts)} (read from Python at every point)"
    isolated = [name for name in declared if getattr(ports[name].component, "isolated", False)]
    if isolated:
        return None, f"{', '.join(isolated)} isolated in a process of its own (isolate = true): its calls go over a pipe"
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
    jacobi = coupling.compiled_scheme == "jacobi"
    order = list(range(len(declared))) if jacobi else [declared.index(name) for name in state.order]
    compiled = CompiledPass(library, calls, kinds, sources, order, jacobi, [ports[name].multiple for name in declared],
                            [ports[name].steps_at_end for name in declared])
    for index, name in enumerate(declared):
        if name in settled:
            compiled.hold_inputs(index, settled[name])
    return CompiledExecutor(compiled), None


class CompiledExecutor(Executor):
    """The compiled executor under the executors' contract: :class:`CompiledPass` runs the steps,
    this class hands it the published values and takes back the run state, warnings and failures."""

    block = COMPILED_BLOCK

    def __init__(self, compiled: CompiledPass) -> None:
        self.compiled = compiled

    def inputs_changed(self) -> None:
        self.compiled.forget_inputs()  # the compiled pass skips sets of unchanged inputs

    def advance(self, state: RunState, count: int) -> None:
        compiled, recorder, ports = self.compiled, state.recorder, state.ports
        declared = state.declared
        for index, name in enumerate(declared):
            compiled.publish(index, state.published[name])
        while count > 0:
            report = compiled.run(state.start, state.step_size, state.stop, state.steps, state.index, count,
                                  state.stop_on_warning, recorder.reserve(count))
            state.index += report.steps
            recorder.commit(report.steps)
            count -= report.steps
            if report.code not in (DONE, WARNING) or (report.code == WARNING and state.stop_on_warning):
                self._raise_failure(state, report)
            self._take_state(state)
            if report.code == WARNING:  # recorded after the step it happened in, in order
                order = declared if compiled.jacobi else state.order
                for index, begin in sorted(compiled.warned(), key=lambda warned: order.index(declared[warned[0]])):
                    name = declared[index]
                    record_warning(state.warnings, state.stop_on_warning, name, ports[name], state.time_at(begin))

    def _take_state(self, state: RunState) -> None:
        """The Python pass's run state from the compiled pass's: published and pending outputs,
        each component's last step end and its clock."""
        compiled, ports = self.compiled, state.ports
        state.pending.clear()
        for index, name in enumerate(state.declared):
            state.published[name] = compiled.published(index)
            pending = compiled.pending(index)
            if pending is not None:
                state.pending[name] = pending
            ports[name].last_end = compiled.last_end(index)
            ports[name].component.stepped_natively(state.time_at(ports[name].last_end))

    def _finish_step(self, state: RunState, failing: str) -> None:
        """Complete base step ``state.index`` after ``failing`` finished it and asked to end the
        simulation (single-rate): from Python, what the compiled pass would have done next (the
        components after it in the stepping order step; Jacobi publishes all at the end), then
        record the row. :meth:`RunState.record` then raises the request."""
        ports, n = state.ports, state.index
        start = state.time_at(n)
        length = state.time_at(n + 1) - start
        jacobi = self.compiled.jacobi
        order = state.declared if jacobi else state.order
        k = order.index(failing)
        # Jacobi: every input from the values at the step's start, every output published at its
        # end; Gauss-Seidel: each from the newest, each published at once.
        values = {name: list(v) for name, v in state.published.items()} if jacobi else state.published
        fresh = {}
        for name in order[:k + 1]:  # stepped already (Gauss-Seidel published those before it): read them now
            if jacobi or name == failing:
                fresh[name] = ports[name].read()
                fail_non_finite(name, ports[name], start, fresh[name])
        if not jacobi:
            state.published.update(fresh)
            fresh = {}
        for name in order[k + 1:]:
            outputs = do_step(state, name, ports[name], start, length, values)
            (fresh if jacobi else state.published)[name] = outputs
        state.published.update(fresh)
        for port in ports.values():
            port.last_end = n + 1
            port.component.stepped_natively(state.time_at(n + 1))
        state.complete_step()

    def _raise_failure(self, state: RunState, report) -> None:
        """Raise what the Python pass raises for the failure ``report`` describes, leaving the
        components and published values as it leaves them: inside step ``state.index``, the
        components due before the failing one have stepped (and published, with Gauss-Seidel),
        the others have not."""
        compiled, ports = self.compiled, state.ports
        declared = state.declared
        failing = declared[report.component]
        call = CALL_NAMES[report.call]
        last_row, column = state.recorder.last_row(), 1
        self._take_state(state)
        for index, name in enumerate(declared):
            width = len(ports[name].outputs)
            # Jacobi publishes none until all stepped; the failing component's own outputs may be
            # half read. Both keep what the last row recorded.
            if compiled.jacobi or name == failing:
                state.published[name] = compiled.typed(index, last_row[column:column + width].tolist())
            column += width
        # The failing component's clock moved on if its doStep itself went through.
        moved = report.code != TERMINATE and (report.code != FAILED or call == "get")
        ports[failing].component.stepped_natively(state.time_at(report.end if moved else report.begin))
        port = ports[failing]
        end = state.time_at(report.end)
        if report.code == FAILED:
            error = port.component.call_failed(call, report.status, end if call == "doStep" else None)
            if isinstance(error, TerminationRequested) and state.finished_terminating(port, error):
                self._finish_step(state, failing)
            raise error
        if report.code == TERMINATE:
            completed = reached(report.last, end)
            error = port.component.termination_requested(report.status, completed)
            if state.finished_terminating(port, error):
                self._finish_step(state, failing)
            raise error
        start = state.time_at(report.begin)
        if report.code == NON_FINITE:
            fail_non_finite(failing, port, start, compiled.published(report.component) if report.end == state.index + 1
                            else compiled.pending_values(report.component))
        record_warning(state.warnings, state.stop_on_warning, failing, port, start)  # with stop_on_warning: raises
        raise AssertionError(f"the compiled pass stopped with code {report.code} and no failure")
