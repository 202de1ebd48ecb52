"""Single-rate passes in Python: every component steps every base step.

:func:`hoisted_pass` is the Python pass of single-rate Gauss-Seidel without a time limit, with
every lookup hoisted out of the loop (it gives what :func:`cosim.engine.stepping.general.iterate`
gives, as the compiled pass does). :func:`single_rate_pass` steps any single-rate system over an arbitrary
interval, for the discard retries' sub-steps.
"""

from __future__ import annotations

import math
from typing import Callable

from cosim.engine.stepping.general import do_step
from cosim.engine.stepping.outcomes import fail_non_finite, record_warning

__all__ = ["hoisted_pass", "single_rate_pass"]


def hoisted_pass(master) -> Callable[[float, float], None] | None:
    """For single-rate Gauss-Seidel without time limit, one closure per base step that does
    exactly what :func:`cosim.engine.stepping.general.iterate` does; None for other systems."""
    if master.coupling != "gauss-seidel" or master.step_timeout or any(p.multiple != 1 for p in master.ports.values()):
        return None
    published = master.published
    plan = []
    for name in master.order:
        port = master.ports[name]
        sources = [(published, instance, index, factor, offset, scaled)
                   for instance, index, factor, offset, scaled in port.sources]
        plan.append((name, port, port.write, port.component.do_step, port.read, port.real_positions, sources))
    warnings, stop_on_warning = master.warnings, master.stop_on_warning
    isfinite = math.isfinite

    def single_rate_step(start: float, length: float) -> None:
        for name, port, write, step, read, reals, sources in plan:
            if write is not None:
                write([p[i][k] * f + o if scaled else p[i][k] for p, i, k, f, o, scaled in sources])
            if step(start, length) == 1:
                record_warning(warnings, stop_on_warning, name, port, start)
            outputs = read()
            if not isfinite(sum([outputs[i] for i in reals])):
                fail_non_finite(name, port, start, outputs)
            published[name] = outputs
            port.last_end = master.index + 1

    return single_rate_step


def single_rate_pass(master, start: float, length: float) -> None:
    """One step of every component over ``[start, start + length]`` (single-rate systems)."""
    ports, published = master.ports, master.published
    if master.coupling == "jacobi":
        snapshot = {name: list(values) for name, values in published.items()}
        fresh = {}
        for spec in master.system.components:
            fresh[spec.name] = do_step(master, spec.name, ports[spec.name], start, length, snapshot)
        published.update(fresh)
    else:
        for name in master.order:
            published[name] = do_step(master, name, ports[name], start, length, published)
