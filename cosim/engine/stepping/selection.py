"""Which pass steps a run, and why the Python one when it is."""

from __future__ import annotations

from cosim.engine.stepping.compiled import compiled_pass
from cosim.engine.stepping.general import GeneralPass
from cosim.engine.stepping.retries import RetryingPass
from cosim.engine.stepping.single_rate import HoistedPass, hoisted_applies
from cosim.engine.stepping.state import RunState, SteppingPass

__all__ = ["choose_pass"]


def choose_pass(state: RunState, settled: dict[str, list], discard_retries: int, compiled: bool,
                loops: list[list[str]] | None = None, error_estimate: bool = False, step_control=None,
                varying: list[str] | None = None) -> tuple[SteppingPass, str | None]:
    """The pass for ``state``: the compiled one where it applies, else the fastest Python pass
    that does (discard retries, hoisted single-rate Gauss-Seidel, the general pass).

    Parameters
    ----------
    state : RunState
        The initialized run (ports wired, start values settled).
    settled : dict of str to list
        Per component, the input values written while settling (see :func:`compiled_pass`).
    discard_retries : int
        Halvings of a step after a Discard (0: none).
    compiled : bool
        Whether the compiled pass may be used.
    loops : list of list of str, optional
        The algebraic loops, for the iterative coupling.
    error_estimate : bool
        Carry the half-step solution along and estimate the coupling error (:mod:`.estimate`).
    step_control : StepControl, optional
        Adapt the macro step of the ``varying`` components (:mod:`.adaptive`).

    Returns
    -------
    tuple of (SteppingPass, str or None)
        The pass, and why it is a Python pass (None for the compiled pass).
    """
    if step_control is not None:
        from cosim.engine.stepping.adaptive import AdaptivePass

        return AdaptivePass(state, step_control, varying or []), "step control (each macro step made whole and as two halves)"
    if error_estimate:
        from cosim.engine.stepping.estimate import EstimatingPass

        return EstimatingPass(state), "the error estimate (the half-step solution carried alongside)"
    if state.coupling == "iterative":
        from cosim.engine.stepping.iterative import IterativePass

        return IterativePass(state, loops or []), "the iterative coupling (loops stepped again until they agree)"
    if not compiled:
        reason = "compiled=False was asked for"
    elif state.step_timeout:
        reason = "a per-step time limit (only the Python pass can interrupt a doStep)"
    elif discard_retries:
        reason = "discard retries (the Python pass saves every component's state at each step)"
    else:
        chosen, reason = compiled_pass(state, settled)
        if chosen is not None:
            return chosen, None
    if discard_retries:
        return RetryingPass(discard_retries), reason
    if hoisted_applies(state):
        return HoistedPass(state), reason
    return GeneralPass(), reason
