"""The FMI functions the master calls directly, bound by us from the FMU's shared library.

Per step the master calls get, set and doStep functions without fmpy's per-call Python wrapper
(about 1 us a call here, a third of a pythonfmu call). It binds them itself, from the
standard's signatures written out below, over the library fmpy loaded (``slave.dll``), rather
than reading fmpy's private table of bound functions: a new fmpy release cannot change what
these calls pass.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, c_bool, c_double, c_float, c_int, c_int8, c_int16, c_int32, c_int64, c_size_t, c_uint, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p

__all__ = ["SIGNATURES", "bind"]

# fmi2Status and fmi3Status are C enums: int.
_STATUS = c_int


def _fmi2_values(element) -> tuple:
    """fmi2GetX / fmi2SetX: (instance, const fmi2ValueReference vr[], size_t nvr, value[])."""
    return (c_void_p, POINTER(c_uint), c_size_t, POINTER(element))


def _fmi3_values(element) -> tuple:
    """fmi3GetX / fmi3SetX: (instance, const fmi3ValueReference vr[], size_t nvr, value[], size_t nValues)."""
    return (c_void_p, POINTER(c_uint32), c_size_t, POINTER(element), c_size_t)


# The FMI 2.0 and 3.0 functions the master calls directly: argument types (the result is the status).
SIGNATURES: dict[str, tuple] = {
    **{f"fmi2{verb}{kind}": _fmi2_values(element) for verb in ("Get", "Set")
       for kind, element in (("Real", c_double), ("Integer", c_int), ("Boolean", c_int))},
    "fmi2DoStep": (c_void_p, c_double, c_double, c_int),
    "fmi2GetBooleanStatus": (c_void_p, c_int, POINTER(c_int)),
    "fmi2GetRealStatus": (c_void_p, c_int, POINTER(c_double)),
    # (instance, vr[], nvr, const fmi2Integer order[], const fmi2Real value[])
    "fmi2SetRealInputDerivatives": (c_void_p, POINTER(c_uint), c_size_t, POINTER(c_int), POINTER(c_double)),
    **{f"fmi3{verb}{kind}": _fmi3_values(element) for verb in ("Get", "Set")
       for kind, element in (("Float64", c_double), ("Float32", c_float), ("Int8", c_int8), ("UInt8", c_uint8),
                             ("Int16", c_int16), ("UInt16", c_uint16), ("Int32", c_int32), ("UInt32", c_uint32),
                             ("Int64", c_int64), ("UInt64", c_uint64), ("Boolean", c_bool))},
    "fmi3DoStep": (c_void_p, c_double, c_double, c_bool, POINTER(c_bool), POINTER(c_bool), POINTER(c_bool), POINTER(c_double)),
}

_PROTOTYPES = {name: ctypes.CFUNCTYPE(_STATUS, *arguments) for name, arguments in SIGNATURES.items()}


def bind(library: ctypes.CDLL, name: str):
    """The FMU's function ``name`` (a key of :data:`SIGNATURES`) from ``library``, with the
    standard's argument types.

    Raises
    ------
    KeyError
        For a function this table does not know.
    AttributeError
        When the library does not export it.
    """
    return _PROTOTYPES[name]((name, library))
