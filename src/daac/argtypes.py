"""argparse ``type=`` converters that refuse bad numbers where they are typed.

``--seed -1``, ``--noise nan``, ``--episodes 0`` or ``--fps 0`` become one line
``daac CMD: error: argument --seed: ...`` (exit 2) instead of a traceback deep
in numpy, or NaNs in the results.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def integer(lo: int = 0, hi: int | None = None, what: str = "") -> Callable[[str], int]:
    """A whole number in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if value < lo or (hi is not None and value > hi):
            rng = f">= {lo}" if hi is None else f"in {lo}..{hi}"
            raise argparse.ArgumentTypeError(f"{value} is out of range (expected {what}{rng})")
        return value

    parse.__name__ = "integer"
    return parse


def real(
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    what: str = "",
) -> Callable[[str], float]:
    """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``); NaN and inf refused."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        low_ok = value > lo if lo_open else value >= lo
        if not (low_ok and value <= hi):
            left = "(" if lo_open else "["
            rng = f"{left}{lo:g}, {hi:g}]" if math.isfinite(hi) else None
            rng = rng or (f"> {lo:g}" if lo_open else f">= {lo:g}")
            raise argparse.ArgumentTypeError(f"{value:g} is out of range (expected {what}{rng})")
        return value

    parse.__name__ = "number"
    return parse


SEED = integer(0, 2**63 - 1, "a seed ")
COUNT = integer(1, what="a count ")
