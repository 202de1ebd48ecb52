"""What every command shares: exit codes, the bad-input error, option types, system options."""

from __future__ import annotations

import argparse

from cosim.system.presets import COUPLINGS

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "BadInput", "positive_float",
           "non_negative_int", "add_system_options"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class BadInput(ValueError):
    """An error in what the user typed; printed without a traceback, exit code 2."""


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def add_system_options(parser: argparse.ArgumentParser) -> None:
    """The options that shape a system, shared by run and export-ssp."""
    parser.add_argument("--step-size", type=positive_float, help="communication step [s] (default: the system's)")
    parser.add_argument("--stop-time", type=positive_float, help="end time [s] (default: 3 nominal periods)")
    parser.add_argument("--coupling", choices=COUPLINGS, help="coupling scheme (default: the system's)")
    parser.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="start value (repeatable)")
    parser.add_argument("--fmu", action="append", metavar="INST=PATH", help="swap a component's FMU (repeatable)")
