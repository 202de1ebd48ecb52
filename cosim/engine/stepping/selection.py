"""Which executor carries a run's coupling out, and why the Python one when it is."""

from __future__ import annotations

from cosim.engine.stepping.compiled import compiled_executor
from cosim.engine.stepping.general import GeneralExecutor
from cosim.engine.stepping.retries import RetryingExecutor
from cosim.engine.stepping.single_rate import HoistedExecutor, hoisted_applies
from cosim.engine.stepping.state import Executor, RunState

__all__ = ["choose_executor"]


def choose_executor(state: RunState, settled: dict[str, list], coupling, discard_retries: int,
                    compiled: bool) -> tuple[Executor, str | None]:
    """The executor of ``coupling`` for ``state``: the compiled one where it applies, else the
    fastest Python executor that does (discard retries, hoisted single-rate Gauss-Seidel, the
    general executor).

    Parameters
    ----------
    state : RunState
        The initialized run (ports wired, start values settled).
    settled : dict of str to list
        Per component, the input values written while settling (see :func:`compiled_executor`).
    coupling : Coupling
        The run's coupling (:mod:`cosim.engine.coupling`).
    discard_retries : int
        Halvings of a step after a Discard (0: none); the Master has refused a coupling that
        cannot step over sub-steps.
    compiled : bool
        Whether the compiled executor may be used.

    Returns
    -------
    tuple of (Executor, str or None)
        The executor, and why it is a Python one (None for the compiled executor).
    """
    if coupling.compiled_scheme is None:
        return GeneralExecutor(coupling), coupling.python_reason
    if not compiled:
        reason = "compiled=False was asked for"
    elif state.step_timeout:
        reason = "a per-step time limit (only the Python pass can interrupt a doStep)"
    elif discard_retries:
        reason = "discard retries (the Python pass saves every component's state at each step)"
    else:
        chosen, reason = compiled_executor(state, settled, coupling)
        if chosen is not None:
            return chosen, None
    if discard_retries:
        return RetryingExecutor(coupling, discard_retries), reason
    if hoisted_applies(state, coupling):
        return HoistedExecutor(state), reason
    return GeneralExecutor(coupling), reason
