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


SEED_MAX = 2**63 - 1
"""The largest seed anywhere (CLI, training configs, sweep specs): the range of a 64-bit
signed integer, what ``torch.manual_seed`` takes; numpy's generators take any int >= 0."""
SEED_EXPECTED = f"a seed in 0..{SEED_MAX}"
"""What a seed out of range is told it should be (the same words everywhere)."""
SEED = integer(0, SEED_MAX, "a seed ")
COUNT = integer(1, what="a count ")
LAM = real(0)
"""lambda of the fixed rule, a finite weight >= 0: ``daac eval --lam`` (--policy fixed)
and ``daac export --lam`` (--rule fixed) take the range ``FixedLambda`` and a
navigator.json's ``rule.lam`` take. Eq. (14) does not bound lambda, and DAAC's own
lambda (eq. 16) is often far above 1, so a fixed rule may be compared at such weights."""
LAM_DEFAULT = 1.0
"""lambda of the fixed rule when --lam is not given."""


def seed_problem(value: int) -> str | None:
    """Why a whole number is not a seed (``'-5 is out of range'``), or None if it is one."""
    return None if 0 <= value <= SEED_MAX else f"{value} is out of range"
