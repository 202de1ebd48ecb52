"""The FMI 3.0 functions that return an ``fmi3Status``, read from the standard's own header
(``fmi3FunctionTypes.h``, as fmpy ships it), so that C written from them has the standard's
exact signatures."""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["status_functions", "argument_names"]


def status_functions(header: Path) -> list[tuple[str, str]]:
    """Every ``typedef fmi3Status fmi3NameTYPE(parameters);`` of ``header``: (name, parameters)
    with the parameters on one line."""
    text = header.read_text()
    return [(name, " ".join(parameters.split()))
            for name, parameters in re.findall(r"typedef\s+fmi3Status\s+(fmi3\w+)TYPE\s*\((.*?)\);", text, re.S)]


def argument_names(parameters: str) -> list[str]:
    """The names in a C parameter list (``"fmi3Instance instance, const fmi3Float64 values[]"``
    gives ``["instance", "values"]``)."""
    names = []
    for parameter in parameters.split(","):
        match = re.search(r"(\w+)\s*(\[\s*\])?\s*$", parameter.strip())
        if match is None or match.group(1) == "void":
            continue
        names.append(match.group(1))
    return names
