"""Recovery actions: a Table 1 policy behind a shield that may also stop and rotate in place."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from _policies import Seeker, Straight
from daac.errors import DaacInputError
from daac.eval.factory import make_policy, policy_for_row, setup_named
from daac.eval.runner import run_episodes
from daac.safety.policy import ShieldedPolicy
from daac.safety.recovery import RecoveryRank, check_extends
from daac.sim.action_sets import ACTION_SETS, TABLE1
from daac.sim.config import LidarConfig, RobotConfig
from test_shield import GAP, WALL, scenario, wall_scan

SPIN = RobotConfig(actions=ACTION_SETS["spin-stop"])  # Table 1, then stop, spin left, spin right
LIDAR = LidarConfig()
STOP, LEFT, RIGHT = 5, 6, 7


class Table1(Straight):
    """Straight ahead, a Table 1 policy (it states its five actions)."""

    actions = TABLE1


class Table1Seeker(Seeker):
    actions = TABLE1


def shielded(inner: object) -> ShieldedPolicy:
    return ShieldedPolicy(inner, SPIN, LIDAR)


@pytest.mark.parametrize("obstacles", [WALL, GAP], ids=["wall", "narrow-gap"])
def test_head_on_approach_never_collides_and_turns_in_place(tmp_path: Path, obstacles: str) -> None:
    path = scenario(tmp_path, "approach", obstacles)
    assert all(r.outcome == "collision" for r in run_episodes(path, Table1(), episodes=3, seed=3))
    pol = shielded(Table1())
    out = run_episodes(path, pol, episodes=3, seed=3, record=True)
    assert all(r.outcome != "collision" and r.min_clearance > 0 for r in out)
    acts = np.concatenate([r.trace["action"] for r in out if r.trace is not None])
    assert np.isin(acts, [LEFT, RIGHT]).any()  # the recovery ran: an in-place turn
    assert not np.isin(acts, [STOP]).any()  # a turn is always possible here: never parked


def test_the_robot_drives_with_the_whole_table_and_the_policy_keeps_its_own() -> None:
    pol = shielded(Table1())
    assert pol.actions == SPIN.actions and pol.n_policy == 5
    assert pol.params["shield_recovery"] == 3.0
    plain = ShieldedPolicy(Table1(), RobotConfig(actions=TABLE1), LIDAR)
    assert plain.recovery is None and plain.params["shield_recovery"] == 0.0


def test_blocked_ahead_the_shield_turns_in_place_to_the_policy_side_and_holds_it() -> None:
    class Prefers(Table1):
        """Ranks straight, then the right turns over the left ones."""

        def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
            self.last = {"q": np.array([[5.0, 1.0, 3.0, 0.0, 2.0]]).repeat(len(obs["scan"]), 0)}
            return np.zeros(len(obs["scan"]), dtype=np.int64)

    pol = shielded(Prefers())
    pol.reset(1)
    scan = wall_scan(0.2)  # 2.3 cm from the disc: no forward step keeps the margin
    first = int(pol.act({"scan": scan, "goal": np.zeros((1, 2))})[0])
    assert first == RIGHT and bool(pol.last["override"][0])
    assert pol.recovery is not None and pol.recovery.held[0] == -1.0
    # the policy now prefers the left turns; the held direction still wins
    pol.inner.act = lambda obs: (  # type: ignore[method-assign]
        setattr(pol.inner, "last", {"q": np.array([[5.0, 3.0, 1.0, 2.0, 0.0]])}),
        np.zeros(1, dtype=np.int64),
    )[1]
    assert int(pol.act({"scan": scan, "goal": np.zeros((1, 2))})[0]) == RIGHT
    pol.episode_start(np.array([True]))  # a new episode forgets it: the policy's side again
    assert int(pol.act({"scan": scan, "goal": np.zeros((1, 2))})[0]) == LEFT
    # open space: the policy's pick runs and clears the held turn
    assert int(pol.act({"scan": wall_scan(3.0), "goal": np.zeros((1, 2))})[0]) == 0
    assert pol.recovery.held[0] == 0.0


def test_recovery_ranks_below_every_policy_action_stop_last() -> None:
    rr = RecoveryRank(SPIN.action_array, 5)
    q = np.array([[0.0, -np.inf, 2.0, -3.0, 1.0], [9.0, 8.0, 7.0, 6.0, 5.0]])
    r = rr.rank(q, np.array([0, 0]))
    assert r.shape == (2, 8)
    assert np.array_equal(r[:, :5], q)
    assert (r[:, 5:].max(axis=1) < np.nanmin(np.where(np.isfinite(q), q, np.nan), axis=1)).all()
    # robot 0 prefers right (its best right turn a3 = 2.0 beats its best left a4 = -3.0;
    # a2 is -inf), robot 1 left (a2 = 8 beats a3 = 7)
    assert list(np.argsort(-r[0, 5:]) + 5) == [RIGHT, LEFT, STOP]
    assert list(np.argsort(-r[1, 5:]) + 5) == [LEFT, RIGHT, STOP]
    rr.ran(np.array([LEFT, 2]))  # robot 0 turned left in place; robot 1 drove
    r = rr.rank(q, np.array([0, 0]))
    assert r[0, LEFT] > r[0, RIGHT] and r[1, LEFT] > r[1, RIGHT]
    rr.ran(np.array([STOP, 0]))  # stop keeps the held direction, a policy action clears it
    assert list(rr.held) == [1.0, 0.0]


def test_without_a_ranking_the_policy_actions_rank_by_nearness_to_its_pick() -> None:
    rr = RecoveryRank(SPIN.action_array, 5)
    r = rr.rank(None, np.array([4]))  # sharp right proposed
    assert int(np.argmax(r[0])) == 4 and r[0, 2] > r[0, 1]  # gentle right before gentle left
    assert r[0, 5:].max() < r[0, :5].min()


def test_a_shield_table_that_does_not_extend_the_policys_is_refused() -> None:
    with pytest.raises(DaacInputError, match="do not extend the policy's") as e:
        ShieldedPolicy(Table1(), RobotConfig(actions=((0.0, 0.0), *TABLE1)), LIDAR)
    assert "shield actions" in str(e.value)
    check_extends(np.array(TABLE1), SPIN.action_array, "x")  # the prefix: accepted


def test_make_policy_and_rows_build_the_recovery_shield() -> None:
    # one Avoidance network (seek), not the default's three: what is built is the same
    pol = make_policy("daac", setup="seek", shield=True, shield_actions="spin-stop")
    assert isinstance(pol, ShieldedPolicy) and pol.n_policy == 5 and len(pol.actions) == 8
    row = policy_for_row("qd-seek+shield-spin-stop")
    assert isinstance(row, ShieldedPolicy) and row.name == "qd-seek+shield-spin-stop"
    assert len(row.actions) == 8 and row.recovery is not None
    with pytest.raises(DaacInputError, match="spin-stop"):  # a typo: the nearest set named
        policy_for_row("daac-seek+shield-spin-stp")
    with pytest.raises(DaacInputError, match="--shield"):
        make_policy("daac", shield_actions="spin-stop")


def test_daac_behind_the_recovery_shield_is_seeded_and_batch_independent() -> None:
    """The same seed, the same episodes; without lidar noise (its draws follow the batch's
    order) the batch size changes nothing: the held turn is per robot. One Avoidance
    network (seek), not the default's three: the check does not depend on the setup."""
    pol = make_policy("daac", setup="seek", shield=True, shield_actions="spin-stop")

    def key(batch: int, noise: float | None) -> list[tuple[str, int, int, int]]:
        out = run_episodes(
            "cluttered-dense", pol, episodes=8, seed=7, batch=batch, noise_std=noise, record=True
        )
        recovered = [int(np.sum(r.trace["action"] >= 5)) if r.trace else -1 for r in out]
        return [(r.outcome, r.steps, r.overrides, k) for r, k in zip(out, recovered, strict=True)]

    assert key(8, None) == key(8, None)
    quiet = key(8, 0.0)
    assert quiet == key(3, 0.0)
    # several robots turned in place (the held turn was exercised in more than one slot)
    assert sum(k > 0 for *_, k in quiet) >= 2


def test_a_recovery_table_that_is_the_policys_own_is_no_recovery() -> None:
    """``--setup spin --shield-actions spin-stop``: the spin policy already has those
    actions, so there is nothing to recover with and the name says plain ``+shield``;
    a table of the same length but other actions is refused."""
    pol = make_policy("daac", setup="spin", shield=True, shield_actions="spin-stop")
    assert isinstance(pol, ShieldedPolicy) and pol.recovery is None
    assert pol.name == "daac+shield" and pol.params["shield_recovery"] == 0.0
    other = tuple((v, -w) for v, w in TABLE1)  # Table 1 mirrored: same length, other turns
    with pytest.raises(DaacInputError, match="do not extend the policy's"):
        ShieldedPolicy(Table1(), RobotConfig(actions=other), LIDAR)


def test_with_the_planner_d_g_at_the_lookahead_is_the_goal_network_alone() -> None:
    """The declared D_g grid behind the planner chose D_g = 2 m; the planner tells the
    controller min(lookahead, path left) <= 2 m, so eq. (15) keeps lambda at 0 and the row
    that runs it is the Goal network's (docs/shield.md, "Session 5")."""
    import dataclasses

    from daac.eval.setups import BENCH_ROWS
    from daac.planning import PlannerConfig

    cfg = PlannerConfig()
    assert cfg.waypoint_distance == "path" and cfg.lookahead == 2.0
    row = "goal+planner+shield-spin-stop"
    assert row in BENCH_ROWS
    goal = policy_for_row(row)
    assert goal.needs_map and len(goal.actions) == 8  # type: ignore[attr-defined]
    st = dataclasses.replace(setup_named("seek"), d_close=cfg.lookahead)
    daac = make_policy("daac", setup=st, planner="astar", shield=True, shield_actions="spin-stop")
    a = run_episodes("turtlebot3-world", goal, episodes=4, seed=11)
    b = run_episodes("turtlebot3-world", daac, episodes=4, seed=11)
    assert [(r.outcome, r.steps) for r in a] == [(r.outcome, r.steps) for r in b]
