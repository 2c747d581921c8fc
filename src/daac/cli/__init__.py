"""The ``daac`` command line: demo, train, eval, bench, render, plot, export, sweep.

:mod:`daac.cli.parser` declares the subcommands and :mod:`daac.cli.commands` runs
them. Bad input (a scenario, a checkpoint, an option) prints one line naming the
file, the field and what was expected, and exits with status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from daac.cli.commands import _setup_from_args
from daac.cli.parser import SKILLS, build_parser
from daac.errors import DaacInputError

__all__ = ["SKILLS", "_setup_from_args", "build_parser", "main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``daac`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DaacInputError as e:
        print(f"daac: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("daac: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `daac ... | head`: the reader left; say nothing more
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
