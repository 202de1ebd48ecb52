"""The ``--set`` grammar: ``instance.variable=VALUE`` assignments and ``instance=PATH`` swaps.

One parser for every option that assigns values (``--set``, ``--grid``, ``--fmu``) and for the
reference's own start values, so a value means the same wherever it is typed.
"""

from __future__ import annotations

import math

from cosim.errors import SystemDescriptionError

__all__ = ["split_assignment", "parse_value", "parse_start_values", "parse_fmu_swaps"]


def split_assignment(text: str, option: str = "--set", form: str = "VALUE") -> tuple[str, str, str]:
    """Split ``instance.variable=VALUE`` (``--set``, ``--grid``) into its three parts, stripped.

    Raises
    ------
    SystemDescriptionError
        Naming the option and the text when it is malformed.
    """
    target, sep, raw = text.partition("=")
    instance, dot, variable = (part.strip() for part in target.partition("."))
    if not sep or not dot or not instance or not variable:
        raise SystemDescriptionError(f"{option} {text!r}: expected instance.variable={form}")
    return instance, variable, raw.strip()


def _list_items(text: str) -> list[str]:
    """The comma-separated items of a list's inside, commas within nested brackets kept."""
    items, depth, current = [], 0, ""
    for char in text:
        depth += {"[": 1, "]": -1}.get(char, 0)
        if char == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += char
    return items + [current] if current.strip() or items else items


def parse_value(text: str, name: str | None = None):
    """A ``--set`` value: ``true``/``false``, an integer, a finite float, ``[v1, v2, ...]``
    (a whole array, nested for more dimensions), else the string itself.

    Raises
    ------
    SystemDescriptionError
        For a non-finite number, naming ``name`` when given.
    """
    stripped = text.strip()
    if stripped.startswith("[") and stripped.endswith("]"):
        return [parse_value(item, name) for item in _list_items(stripped[1:-1])]
    lowered = stripped.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return stripped  # a list's string items are stripped as the whole value is
    if not math.isfinite(value):
        raise SystemDescriptionError(f"{name + ': ' if name else ''}value {stripped!r} is not finite")
    return value


def parse_start_values(pairs: list[str], option: str = "--set") -> dict[str, tuple[object, str]]:
    """``--set`` texts as ``{"instance.variable": (value, what the user typed)}``; every
    malformed or non-finite one reported at once.

    Raises
    ------
    SystemDescriptionError
        Listing every problem.
    """
    result, problems = {}, []
    for text in pairs:
        try:
            instance, variable, raw = split_assignment(text, option)
            key = f"{instance}.{variable}"
            result[key] = (parse_value(raw, key), f"{option} {key}={raw}")
        except SystemDescriptionError as error:
            problems += error.problems
    if problems:
        raise SystemDescriptionError(problems)
    return result


def parse_fmu_swaps(pairs: list[str]) -> dict[str, tuple[str, str]]:
    """``--fmu`` texts as ``{instance: (path, what the user typed)}``; every malformed one
    reported at once.

    Raises
    ------
    SystemDescriptionError
        Listing every problem.
    """
    result, problems = {}, []
    for text in pairs:
        key, sep, value = text.partition("=")
        if not sep:
            problems.append(f"--fmu {text!r}: expected instance=VALUE")
            continue
        result[key.strip()] = (value.strip(), f"--fmu {key.strip()}={value.strip()}")
    if problems:
        raise SystemDescriptionError(problems)
    return result
