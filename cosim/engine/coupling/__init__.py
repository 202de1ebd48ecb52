"""The coupling algorithms, one module each, and the one registry that names them.

A system, an SSP annotation, ``--coupling`` and the Python API name a coupling; the name is
looked up here (:func:`coupling_named`), and an unknown one is an error wherever it came from.
Adding a coupling is a module with a :class:`~cosim.engine.coupling.base.Coupling` subclass and
its line in :data:`COUPLINGS` (docs/architecture.md, "Adding a coupling"). The error estimate and
step control (:mod:`.error_estimate`, :mod:`.step_control`) are algorithms over one of these,
chosen by options, not by name.
"""

from __future__ import annotations

from cosim.engine.coupling.base import Coupling
from cosim.engine.coupling.gauss_seidel import GaussSeidel
from cosim.engine.coupling.iterative import Iterative
from cosim.engine.coupling.jacobi import Jacobi
from cosim.errors import SystemDescriptionError, did_you_mean

__all__ = ["COUPLINGS", "COUPLING_NAMES", "Coupling", "coupling_named"]

COUPLINGS: dict[str, type[Coupling]] = {coupling.name: coupling for coupling in (GaussSeidel, Jacobi, Iterative)}
"""Every coupling by its name, in the order ``--help`` lists them."""

COUPLING_NAMES = tuple(COUPLINGS)


def coupling_named(name: str, where: str = "coupling") -> type[Coupling]:
    """The coupling called ``name``.

    Raises
    ------
    SystemDescriptionError
        For any other name, saying ``where`` it was given, the names there are and the nearest.
    """
    coupling = COUPLINGS.get(name) if isinstance(name, str) else None
    if coupling is None:
        raise SystemDescriptionError(f"{where} = {name!r}: must be one of {', '.join(COUPLINGS)}"
                                     f"{did_you_mean(name, COUPLINGS) if isinstance(name, str) else ''}")
    return coupling
