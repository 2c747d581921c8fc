"""The shield's hold (``ShieldConfig.hold_margin``, docs/shield.md "Session 14").

Session 13's one shielded validation collision, scripted: a robot 1.9 cm from a wall
(inside the 2 cm margin) has no action allowed and turns in place; one scan then reads
the nearest beams up to 2.5 cm too far (0.221 m), a sharp forward turn passes tier 1,
and on the exact scan that turn touches the wall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _policies import Straight
from _scripts import load_script
from daac.eval.factory import make_policy
from daac.safety import Shield, ShieldConfig
from daac.safety.policy import ShieldedPolicy
from daac.safety.shield import HOLD_MARGIN, PLAN_COLS
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS
from daac.sim.config import LidarConfig, RobotConfig
from test_shield import Guarded

LIDAR = LidarConfig()
ROBOT = RobotConfig(actions=ACTION_SETS["spin-stop"])  # Table 1, stop, turn left, turn right
HOLD = ShieldConfig(hold_margin=HOLD_MARGIN)
RANK = np.array([[0.0, 1.0, 2.0, 3.0, 4.0]])  # the policy prefers a5 (sharp right), then a4


def wall(distance: float, bearing_deg: float) -> np.ndarray:
    """Ranges (beams,) of an endless straight wall, its nearest point ``distance`` metres
    away at ``bearing_deg`` (robot frame)."""
    c = np.cos(LIDAR.angles - math.radians(bearing_deg))
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, distance / np.maximum(c, 1e-9), np.inf)
    return np.minimum(r, LIDAR.range_max)


EXACT = wall(0.196, -6.3)  # the crash: 0.196 m from the wall's nearest point, near ahead
NOISY = np.maximum(EXACT, 0.221)  # one draw reads the nearest beams 0.221 m (up to 2.5 cm far)


def moves(shield: Shield, a: int) -> bool:
    return bool(shield.actions[a, 0] != 0.0)


def run(shield: Shield, scans: list[np.ndarray], plan: np.ndarray) -> list[tuple[int, int]]:
    """(tier, action) of each decision, the robot proposing a1 (straight) with RANK."""
    rec = shield.recovery(5)
    rec.reset(len(plan))
    out = []
    for sc in scans:
        d = shield.decide_with_recovery(
            np.repeat(sc[None], len(plan), 0), np.zeros(len(plan), np.int64),
            np.repeat(RANK, len(plan), 0), plan, rec,
        )  # fmt: skip
        out.append((int(d.tier[0]), int(d.action[0])))
    return out


def test_the_rule_reads_the_hold_from_the_lidar_noise() -> None:
    assert HOLD_MARGIN == C.LIDAR_NOISE_STD == LidarConfig().noise_std
    assert ShieldConfig().hold_margin == 0.0  # off: its declared verdict failed (docs/shield.md)
    with pytest.raises(ValueError, match="hold_margin"):
        ShieldConfig(hold_margin=-0.01)


def test_held_then_a_noisy_scan_old_shield_moves_into_the_wall_the_hold_does_not() -> None:
    off = Shield(ROBOT, LIDAR, ShieldConfig(hold_margin=0.0))
    on = Shield(ROBOT, LIDAR, HOLD)
    exact = off.decide(EXACT[None], np.zeros(1, np.int64))
    assert exact.tier[0] == 0  # inside the margin: nothing is allowed on the exact scan
    scans = [EXACT] * 11 + [NOISY]
    old = run(off, scans, Shield.new_plan(1))
    assert all(t == 0 and not moves(off, a) for t, a in old[:11])  # held, turning in place
    tier, a = old[11]
    assert tier == 1 and moves(off, a)  # the noisy draw lets a forward action pass...
    assert exact.berth[0, a] <= 0.0  # ...one that touches the wall on the exact scan
    plan = Shield.new_plan(1)
    new = run(on, scans, plan)
    assert new[:11] == old[:11]  # the same until the noisy draw
    assert not moves(on, new[11][1]) and plan[0, 4] == 1  # it stays put, still held
    # a later scan that really is clear (the wall 0.5 m away) lets it move and ends the hold
    tier, a = run(on, [wall(0.5, -6.3)], plan)[0]
    assert tier == 1 and moves(on, a) and plan[0, 4] == 0


def test_a_held_robot_can_still_drive_away_from_the_wall() -> None:
    """The rule's exit: held 1.9 cm from a wall behind it on the left (bearing 135 deg),
    straight ahead gains 1.4 cm by the first checked sample, above margin + hold."""
    on = Shield(ROBOT, LIDAR, HOLD)
    plan = Shield.new_plan(1)
    plan[0, 4] = 1  # held
    d = on.decide(wall(0.196, 135.0)[None], np.zeros(1, np.int64), plan=plan)
    assert d.tier[0] == 1 and d.action[0] == 0 and plan[0, 4] == 0


def test_the_hold_is_per_robot_batch_independent_and_cleared_at_a_new_episode() -> None:
    """Robot 0 is held by the exact scans, robot 1 sees a clear wall; both then get the
    noisy draw: robot 0 stays put, robot 1 (never held) takes the forward turn. Each row
    decides as it would alone, and ``episode_start`` clears the hold of its robots only."""
    far = wall(0.5, -6.3)
    pol = ShieldedPolicy(_Ranked(), ROBOT, LIDAR, HOLD)
    pol.reset(2)
    for _ in range(5):
        pol.act({"scan": np.stack([EXACT, far]).astype(np.float32)})
    assert pol.plan.shape == (2, PLAN_COLS) and list(pol.plan[:, 4]) == [1, 0]
    both = pol.act({"scan": np.stack([NOISY, NOISY]).astype(np.float32)})
    assert pol.shield.actions[both[0], 0] == 0.0 and pol.shield.actions[both[1], 0] > 0.0
    alone = ShieldedPolicy(_Ranked(), ROBOT, LIDAR, HOLD)
    for first in (EXACT, far):
        alone.reset(1)
        for _ in range(5):
            alone.act({"scan": first[None].astype(np.float32)})
        a = alone.act({"scan": NOISY[None].astype(np.float32)})
        assert a[0] == both[0 if first is EXACT else 1]
    pol.act({"scan": np.stack([EXACT, EXACT]).astype(np.float32)})  # both held now
    assert list(pol.plan[:, 4]) == [1, 1]
    pol.episode_start(np.array([False, True]))
    assert list(pol.plan[:, 4]) == [1, 0]
    pol.reset(2)
    assert not pol.plan[:, 4].any()


def test_decide_one_keeps_the_same_hold_and_reset_one_clears_it() -> None:
    """The robot's path (``ShieldedNavigator.act``, the ROS filter: ``Shield.decide_one``)
    holds as the batched one does; ``reset_one`` (``ShieldedNavigator.reset``) forgets it."""
    on = Shield(ROBOT, LIDAR, HOLD)
    rec = on.recovery(5)
    rec.reset(1)
    scans = [EXACT] * 4 + [NOISY]
    one = [on.decide_one(s, 0, RANK[0], rec) for s in scans]
    assert one == [a for _, a in run(Shield(ROBOT, LIDAR, HOLD), scans, Shield.new_plan(1))]
    assert not moves(on, one[-1])
    on.reset_one()
    rec.reset(1)
    assert moves(on, on.decide_one(NOISY, 0, RANK[0], rec))  # not held: the noisy pass again


def test_a_table1_robot_is_never_held() -> None:
    """No v = 0 action: its tier-0 fallback moves on, so its next scan is a new view."""
    t1 = Shield(RobotConfig(), LIDAR, HOLD)
    plan = Shield.new_plan(1)
    d = t1.decide(EXACT[None], np.zeros(1, np.int64), plan=plan)
    assert d.tier[0] == 0 and plan[0, 4] == 0


class _Ranked(Straight):
    """Straight ahead, ranking a5 first (``last["q"]``), reading only the scan's length."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.last = {"q": np.repeat(RANK, len(obs["scan"]), 0)}
        return super().act(obs)


def test_held_or_not_the_shield_reads_nothing_but_the_scan() -> None:
    pol = ShieldedPolicy(Straight(), ROBOT, LIDAR, HOLD)
    pol.reset(1)
    for sc in (EXACT, EXACT, NOISY):
        obs = Guarded({"scan": sc[None].astype(np.float32), "goal": np.zeros((1, 2)),
                       "pose": np.zeros((1, 3))})  # fmt: skip
        pol.act(obs)
        assert obs.read == {"scan"}
    assert pol.plan[0, 4] == 1


def test_shield_hold_script_changes_only_the_hold_of_shielded_policies() -> None:
    """benchmarks/shield_hold.py: ``shield=True`` becomes the default config plus the hold;
    unshielded calls and explicit configs pass through as they are."""
    mod = load_script("shield_hold")
    seen: list[object] = []
    make = mod.with_hold(lambda name, **kw: seen.append(kw.get("shield")), 0.01)
    make("daac", shield=True)
    make("daac")
    mine = ShieldConfig(margin=0.03)
    make("daac", shield=mine)
    assert seen[0] == ShieldConfig(hold_margin=0.01) and seen[1] is None and seen[2] is mine
    policy = mod.with_hold(make_policy, 0.01)("fixed", shield=True, shield_actions="spin-stop")
    assert policy.shield.config.hold_margin == 0.01 and policy.recovery is not None
    with pytest.raises(SystemExit):
        mod.main(["--hold-margin", "-1", "rule"])
