"""The recovery order in the shield's kernel against the rule written out plainly.

docs/shield.md, "Session 5": the policy's actions keep the policy's order (or, without a
ranking, nearness to its pick in (v / v_max, w / w_max)); the recovery actions rank below
the worst finite policy rank, the in-place turn on the held side first (else the side of
the policy's best-ranked turning action), then the other turns, any other extra action,
stop last. The reference below is that rule in plain Python; the kernel must rank and
choose exactly as a shield given the reference's full ranking does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from daac.safety import Shield, ShieldConfig
from daac.safety.recovery import RecoveryRank
from daac.sim.action_sets import ACTION_SETS
from daac.sim.config import LidarConfig, RobotConfig
from test_shield import wall_scan

Table = tuple[tuple[float, float], ...]
# Table 1 + stop, spin left, spin right (the shipped set)
SPIN_STOP: Table = ACTION_SETS["spin-stop"]
# four policy actions, then extras in another order: spin left, a creep (v > 0: "other
# extra"), stop, spin right
ODD: Table = (
    (0.3, 0.0), (0.2, 0.5), (0.2, -0.5), (0.1, -0.2),
    (0.0, 0.8), (0.05, 0.0), (0.0, 0.0), (0.0, -0.8),
)  # fmt: skip
# a policy that only turns right (no left turn to take the side from)
RIGHT_ONLY: Table = ((0.3, 0.0), (0.2, -0.5), (0.0, 0.0), (0.0, 0.6), (0.0, -0.6))
CASES = [(SPIN_STOP, 5), (ODD, 4), (RIGHT_ONLY, 2)]


def reference_rank(acts: Table, kp: int, q: list[float] | None, p: int, held: float) -> np.ndarray:
    """One robot's ranking of the whole table, the rule written out."""
    vmax = max(max(abs(v) for v, _ in acts), 1e-9)
    wmax = max(max(abs(w) for _, w in acts), 1e-9)
    if q is None:  # nearer the pick is better
        pv, pw = acts[p][0] / vmax, acts[p][1] / wmax
        q = [-math.hypot(v / vmax - pv, w / wmax - pw) for v, w in acts[:kp]]

    def best(xs: list[float]) -> float:  # numpy's max: NaN if any is NaN
        return math.nan if any(math.isnan(x) for x in xs) else max(xs, default=-math.inf)

    left = best([q[a] for a in range(kp) if acts[a][1] > 0])
    right = best([q[a] for a in range(kp) if acts[a][1] < 0])
    side = held if held != 0 else (1.0 if left >= right else -1.0)
    finite = [x for x in q if math.isfinite(x)]
    floor = (min(finite) if finite else 0.0) - 10.0
    out = list(q)
    for v, w in acts[kp:]:
        if v == 0 and w == 0:
            order = 0.0  # stop last
        elif v == 0:
            order = 3.0 if math.copysign(1.0, w) == side else 2.0  # the held side first
        else:
            order = 1.0
        out.append(floor - 4.0 + order)
    return np.array(out)


def reference_held(acts: Table, kp: int, a: int, held: float) -> float:
    """The held side after action a ran."""
    if a < kp:
        return 0.0
    v, w = acts[a]
    return math.copysign(1.0, w) if v == 0 and w != 0 else held


def random_q(rng: np.random.Generator, n: int, kp: int) -> np.ndarray:
    """Rankings with ties, NaN and +-inf, rows all NaN / all -inf, and huge magnitudes."""
    q = np.round(rng.normal(0.0, 2.0, (n, kp)), 1)  # rounded: ties
    q[rng.random((n, kp)) < 0.08] = np.nan
    q[rng.random((n, kp)) < 0.08] = -np.inf
    q[rng.random((n, kp)) < 0.04] = np.inf
    q[rng.random(n) < 0.05] = np.nan
    q[rng.random(n) < 0.05] = -np.inf
    q[rng.random(n) < 0.05] *= 1e17  # the recovery ranks round onto each other
    return q


def same_order(a: np.ndarray, b: np.ndarray) -> bool:
    """Two rankings the kernel cannot tell apart (it compares with > and isnan only)."""
    return bool(
        np.array_equal(a[:, None] > a[None, :], b[:, None] > b[None, :])
        and np.array_equal(np.isnan(a), np.isnan(b))
    )


@pytest.mark.parametrize(("acts", "kp"), CASES, ids=["spin-stop", "odd", "right-only"])
def test_the_kernels_ranking_is_the_rule(acts: Table, kp: int) -> None:
    rng = np.random.default_rng(kp)
    n = 3000
    rec = RecoveryRank(np.array(acts), kp)
    for ranked in (True, False):
        q = random_q(rng, n, kp) if ranked else None
        prop = rng.integers(0, kp, n)
        held = rng.choice([-1.0, 0.0, 1.0], n)
        rec.held = held.copy()
        got = rec.rank(q, prop)
        for i in range(n):
            qi = None if q is None else list(q[i])
            want = reference_rank(acts, kp, qi, int(prop[i]), held[i])
            if ranked:
                np.testing.assert_array_equal(got[i], want)
            else:  # minus the squared distance: the same order as minus the distance
                assert same_order(got[i], want), (i, got[i], want)
        np.testing.assert_array_equal(rec.held, held)  # ranking does not change it
        ran = rng.integers(0, len(acts), n)
        rec.ran(ran)
        want_held = [reference_held(acts, kp, int(a), h) for a, h in zip(ran, held, strict=True)]
        np.testing.assert_array_equal(rec.held, want_held)


def clutter(rng: np.random.Generator, n: int, lidar: LidarConfig) -> np.ndarray:
    """Scans where the shield must act: close clutter, walls 2-5 cm from the disc."""
    scans = rng.uniform(0.15, 2.0, (n, lidar.beams))
    scans[rng.random((n, lidar.beams)) < 0.5] = 2.0
    c = np.cos(lidar.angles)
    for i in np.flatnonzero(rng.random(n) < 0.4):
        d = rng.uniform(0.2, 0.23)
        with np.errstate(divide="ignore"):
            wall = np.where(c > 1e-9, d / np.maximum(c, 1e-9), np.inf)
        scans[i] = np.minimum(wall, lidar.range_max)
    return scans


@pytest.mark.parametrize("nearest", [False, True], ids=["ranked", "nearest-first"])
@pytest.mark.parametrize(("acts", "kp"), CASES[:2], ids=["spin-stop", "odd"])
def test_the_kernel_chooses_as_the_reference_ranking_does(
    acts: Table, kp: int, nearest: bool
) -> None:
    """decide_with_recovery (batch) and decide_one (one robot) run the same actions as
    a shield without recovery given the reference's full ranking, and hold the turns the
    reference holds."""
    lidar = LidarConfig()
    shield = Shield(RobotConfig(actions=acts), lidar, ShieldConfig(nearest=nearest))
    rng = np.random.default_rng(7 + kp)
    n = 400
    scans = clutter(rng, n, lidar)
    for ranked in (True, False):
        q = random_q(rng, n, kp) if ranked else None
        prop = rng.integers(0, kp, n)
        held = rng.choice([-1.0, 0.0, 1.0], n)
        ref = np.stack(
            [
                reference_rank(acts, kp, None if q is None else list(q[i]), int(prop[i]), held[i])
                for i in range(n)
            ]
        )
        want = shield.decide(scans, prop, ref, Shield.new_plan(n))
        rec = shield.recovery(kp)
        rec.held = held.copy()
        got = shield.decide_with_recovery(scans, prop, q, Shield.new_plan(n), rec)
        np.testing.assert_array_equal(got.action, want.action)
        np.testing.assert_array_equal(got.tier, want.tier)
        assert got.override.mean() > 0.2 and (got.action >= kp).mean() > 0.1  # recovery ran
        assert len(set(got.action[got.action >= kp].tolist())) > 1  # more than one extra
        want_held = [
            reference_held(acts, kp, int(a), h) for a, h in zip(want.action, held, strict=True)
        ]
        np.testing.assert_array_equal(rec.held, want_held)
        one = shield.recovery(kp)
        for i in range(0, n, 4):  # one robot at a time, each with its own held side
            shield.reset_one()
            one.held = np.array([held[i]])
            qi = None if q is None else q[i]
            assert shield.decide_one(scans[i], int(prop[i]), qi, one) == want.action[i]
            assert one.held[0] == want_held[i]


def test_a_recovery_for_another_table_is_refused() -> None:
    shield = Shield(RobotConfig(actions=SPIN_STOP), LidarConfig())
    other = RecoveryRank(np.array(ODD[:7]), 4)  # 7 actions, the shield has 8
    scan = np.full((1, LidarConfig().beams), 2.0)
    with pytest.raises(ValueError, match="recovery ranks 7 actions"):
        shield.decide_with_recovery(scan, np.zeros(1, dtype=np.int64), None, None, other)
    with pytest.raises(ValueError, match=r"rank must be \(1, 5\)"):  # the policy's 5 only
        shield.decide_with_recovery(
            scan, np.zeros(1, dtype=np.int64), np.zeros((1, 8)), None, shield.recovery(5)
        )


def test_a_planned_recovery_turn_sets_the_held_turn_and_the_next_decision_honours_it() -> None:
    """Tier 2 (the rest of a certified escape, the plan) may run a recovery turn: the held
    turn is updated on that exit too, and the next override turns to the held side, not to
    the side of the policy's best-ranked turn.

    On spin-stop the shield leaves no plan of its own (a table that can stay put needs only
    the step for tier 1), so the plans are set by hand, as a caller that keeps plans may:
    ``plan`` is read and updated in place."""
    lidar = LidarConfig()
    shield = Shield(RobotConfig(actions=SPIN_STOP), lidar)
    kp, left, right = 5, 6, 7
    e_left, e_right = 0, 1  # shield.escapes: the sharpest left turn's circle, the right's
    assert [SPIN_STOP[e][1] > 0 for e in shield.escapes] == [True, False]
    # robot 0: one return 0.19 m to its right; robot 1: the same to its left. The disc
    # (radius 0.177) is 0.013 m from it, inside the 0.02 m margin: no step is safe for ever
    side = np.full((2, lidar.beams), lidar.range_max)  # nothing else there
    b = int(np.argmin(np.abs(lidar.angles + math.pi / 2)))
    side[0, b] = side[1, lidar.beams - 1 - b] = 0.19
    # each plan: turn in place away from the return, then circle away from it (clear)
    plan = np.array([[left, left, 0, e_left, 0], [right, right, 0, e_right, 0]], dtype=np.int64)
    rec = shield.recovery(kp)
    rec.reset(2)
    straight = np.zeros(2, dtype=np.int64)
    planned = shield.decide_with_recovery(side, straight, None, plan, rec)
    np.testing.assert_array_equal(planned.tier, [2, 2])
    np.testing.assert_array_equal(planned.action, [left, right])
    np.testing.assert_array_equal(rec.held, [1.0, -1.0])  # set by the planned turns
    # what is left of each plan: its circle's own action
    np.testing.assert_array_equal(plan[:, 0], [shield.escapes[e_left], shield.escapes[e_right]])
    assert (shield.decide(side, straight).tier == 0).all()  # without the plans: the fallback

    # next: a wall 0.2 m ahead, every policy action forbidden, stop and both turns allowed.
    # Robot 0's policy ranks its right turns best, robot 1's its left turns.
    ahead = np.repeat(wall_scan(0.2), 2, axis=0)
    q = np.array([[0.0, 1.0, 3.0, 1.0, 3.0], [0.0, 3.0, 1.0, 3.0, 1.0]])
    held = shield.decide_with_recovery(ahead, straight, q, plan, rec)
    np.testing.assert_array_equal(held.tier, [1, 1])
    assert not held.allowed[:, :kp].any() and held.allowed[:, kp:].all()
    np.testing.assert_array_equal(held.action, [left, right])  # the held sides
    np.testing.assert_array_equal(rec.held, [1.0, -1.0])
    fresh = shield.recovery(kp)  # no held turn: the side of the policy's best-ranked turn
    unheld = shield.decide_with_recovery(ahead, straight, q, Shield.new_plan(2), fresh)
    np.testing.assert_array_equal(unheld.action, [right, left])
