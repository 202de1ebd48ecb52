"""The raw FMI entry points of one instance, as a component hands them to the compiled pass.

Plain addresses and value references: the component knows its FMU's functions, the engine's
compiled pass (:mod:`cosim.engine.stepping.native`) calls them from C.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["NativeCalls"]


@dataclass(frozen=True)
class NativeCalls:
    """What the compiled pass needs of one FMU instance.

    Attributes
    ----------
    version : int
        2 or 3: the FMI calling convention (FMI 3 value calls take the number of values, and
        its doStep reports a request to terminate).
    instance : int
        The instance address (``fmi2Component``, ``fmi3Instance``).
    do_step : int
        Address of the FMU's ``fmi2DoStep`` or ``fmi3DoStep``.
    get, set : list of (element type, function address, value references, positions)
        One entry per FMI call: the element type is a key of :data:`cosim.engine.stepping.native.gauss_seidel.ELEMENT_TYPES`;
        ``positions`` say where each value sits among the outputs read (get) or the inputs
        written (set).
    """

    version: int
    instance: int
    do_step: int
    get: list[tuple[str, int, list[int], list[int]]]
    set: list[tuple[str, int, list[int], list[int]]]
