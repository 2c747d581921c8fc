"""The ``daac`` command line: demo, train, eval, bench, render, plot, export, ensemble, sweep.

:mod:`daac.cli.parser` declares the subcommands and :mod:`daac.cli.commands` runs
them. Bad input (a scenario, a checkpoint, an option) prints one line naming the
file, the field and what was expected, and exits with status 2.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from daac.cli.commands import _setup_from_args
from daac.cli.parser import SKILLS, build_parser
from daac.errors import DaacInputError

__all__ = ["SKILLS", "_setup_from_args", "build_parser", "main"]


PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:  # fmt: skip
    """daac's own warnings as one line ``daac: warning: ...`` (not Python's file:line form)."""
    if Path(filename).resolve().is_relative_to(PACKAGE_DIR):
        print(f"daac: warning: {message}", file=file or sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


_SHOW_WARNING = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``daac`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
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
