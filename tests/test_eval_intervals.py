"""Wilson score intervals and the Student-t interval of a mean over seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daac.eval.metrics import summarize
from daac.eval.runner import EpisodeResult
from daac.stats import Z95, mean_interval, t975, wilson

# Newcombe (1998), "Two-sided confidence intervals for the single proportion", Stat. Med.
# 17:857-872, Table I, method 3 (Wilson score interval without continuity correction).
NEWCOMBE = [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
]


@pytest.mark.parametrize(("k", "n", "lo", "hi"), NEWCOMBE)
def test_wilson_matches_newcombes_table(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson(k, n)
    assert got == pytest.approx((lo, hi), abs=6e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 5), (3, 7), (990, 1000), (1000, 1000), (37, 40)])
def test_wilson_bounds_invert_the_score_test(k: int, n: int) -> None:
    # the Wilson bounds are the P where |p - P| = z sqrt(P (1 - P) / n) (score-test inversion)
    p = k / n
    lo, hi = wilson(k, n)
    assert 0.0 <= lo <= p <= hi <= 1.0
    for b in (lo, hi):
        if 0.0 < b < 1.0:
            assert abs(p - b) == pytest.approx(Z95 * math.sqrt(b * (1 - b) / n), rel=1e-9)
    # the complement's interval mirrors this one
    lo2, hi2 = wilson(n - k, n)
    assert (lo2, hi2) == pytest.approx((1 - hi, 1 - lo), abs=1e-12)


def test_wilson_edge_cases() -> None:
    assert all(math.isnan(v) for v in wilson(0, 0))
    assert wilson(1000, 1000)[1] == 1.0 and wilson(1000, 1000)[0] == pytest.approx(0.99617, 1e-4)
    with pytest.raises(ValueError):
        wilson(5, 4)


def test_mean_interval_over_seeds() -> None:
    m, s, lo, hi = mean_interval([0.9, 0.8, 1.0, 0.7])
    assert m == pytest.approx(0.85) and s == pytest.approx(np.std([0.9, 0.8, 1.0, 0.7], ddof=1))
    assert (lo, hi) == pytest.approx((m - 3.1824 * s / 2, m + 3.1824 * s / 2))
    assert t975(1) == pytest.approx(12.7062) and t975(1000) == Z95
    one = mean_interval([0.5, float("nan")])
    assert one[0] == 0.5 and math.isnan(one[1]) and math.isnan(one[2])


def _result(outcome: str) -> EpisodeResult:
    return EpisodeResult(
        scenario="s",
        policy="p",
        index=0,
        seed=0,
        outcome=outcome,
        goals_reached=int(outcome == "success"),
        num_goals=1,
        steps=10,
        path_length=1.0,
        shortest=1.0,
        spl=1.0,
        min_clearance=0.5,
        mean_speed=0.2,
        decision_ms=0.1,
        episode_return=1.0,
    )


def test_summary_carries_wilson_intervals() -> None:
    res = [_result("success")] * 81 + [_result("collision")] * 15 + [_result("timeout")] * 167
    s = summarize(res)
    assert s["success_ci"] == pytest.approx([0.2553, 0.3662], abs=6e-5)
    assert s["collision_ci"] == pytest.approx(list(wilson(15, 263)))
    assert s["timeout_ci"] == pytest.approx(list(wilson(167, 263)))
    assert all(math.isnan(v) for v in summarize([])["success_ci"])
