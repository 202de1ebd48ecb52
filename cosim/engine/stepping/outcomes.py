"""What every pass does with a step's outcome: warnings recorded (or fatal), non-finite outputs refused."""

from __future__ import annotations

import math

from cosim.engine.stepping.ports import Port
from cosim.errors import ComponentError

__all__ = ["record_warning", "fail_non_finite"]


def record_warning(warnings: list[str], stop_on_warning: bool, name: str, port: Port, start: float) -> None:
    """Record an FMI Warning of ``name``'s doStep at ``start`` [s] in ``warnings``.

    Raises
    ------
    ComponentError
        With ``stop_on_warning``.
    """
    messages = port.component.log_messages()
    if stop_on_warning:
        raise ComponentError(name, "doStep", start, "returned fmi2Warning (stop_on_warning)", 1, messages)
    warnings.append(f"{name}: doStep returned fmi2Warning at t = {start!r} s" + (f": {messages[-1]}" if messages else ""))


def fail_non_finite(name: str, port: Port, start: float, outputs: list) -> None:
    """Raise a :class:`ComponentError` naming every non-finite Real output (none: return)."""
    bad = [f"{port.outputs[i]} = {outputs[i]!r}" for i in port.real_positions if not math.isfinite(outputs[i])]
    if bad:
        raise ComponentError(name, "doStep", start, "non-finite output after the step: " + ", ".join(bad), None,
                             port.component.log_messages())
