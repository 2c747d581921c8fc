"""Confidence intervals for rates and means over seeds (plain math, any layer may use it).

``wilson`` is the Wilson score interval for a binomial proportion (Wilson 1927;
Newcombe 1998, method 3): unlike the normal ("Wald") interval it stays inside
[0, 1] and is not empty at 0 or n successes, which is where our rates live
(a 99% success rate over 1,000 episodes). ``mean_interval`` is the Student-t
interval of a mean over a few seeds (``daac sweep``'s tables).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054
"""Two-sided 95% standard-normal quantile, Phi^-1(0.975)."""

# Student-t 0.975 quantiles for 1..30 degrees of freedom (standard tables; then ~Z95).
_T975: tuple[float, ...] = (
    12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
    2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
    2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423,
)  # fmt: skip


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of ``successes`` out of ``n`` trials.

    ``n == 0`` gives ``(nan, nan)``: no data, no interval.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def t975(dof: int) -> float:
    """Student-t 0.975 quantile for ``dof`` degrees of freedom (table; normal beyond 30)."""
    if dof < 1:
        return math.nan
    return _T975[dof - 1] if dof <= len(_T975) else Z95


def mean_interval(values: Sequence[float]) -> tuple[float, float, float, float]:
    """``(mean, std, lo, hi)`` over ``values`` (e.g. seeds): sample std (ddof 1) and the
    95% Student-t interval of the mean. NaNs are dropped; one value has no spread (nan)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return (math.nan, math.nan, math.nan, math.nan)
    m = float(x.mean())
    if len(x) == 1:
        return (m, math.nan, math.nan, math.nan)
    s = float(x.std(ddof=1))
    h = t975(len(x) - 1) * s / math.sqrt(len(x))
    return (m, s, m - h, m + h)
