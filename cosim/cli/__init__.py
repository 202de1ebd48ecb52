"""The ``hopper-cosim`` command line.

Exit codes: 0 success, 1 a simulation failed, 2 bad input (one line per problem, no traceback
unless ``--debug``), 130 interrupted. :mod:`cosim.cli.parser` holds the commands and options,
one module per command group runs them.
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    from cosim.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, BadInput
    from cosim.cli.parser import build_parser

    # Line by line even into a pipe or a log, so results and the progress on stderr interleave
    # in the order they happened.
    if hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(line_buffering=True)
    parser = build_parser()
    args = parser.parse_args(argv)
    from cosim.errors import ComponentError, SystemDescriptionError

    try:
        return args.run(args)
    except (BadInput, SystemDescriptionError) as error:
        if args.debug:
            raise
        for line in str(error).splitlines():
            print(f"hopper-cosim: error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ComponentError, RuntimeError, ArithmeticError, OSError) as error:
        if args.debug:
            raise
        print(f"hopper-cosim: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
