"""Which allowed action replaces a forbidden pick: ``ShieldConfig.rank`` and ``nearest``."""

from __future__ import annotations

import numpy as np
import pytest

from _policies import Straight
from daac.safety import Shield, ShieldConfig
from daac.safety.policy import ShieldedPolicy, policy_rank
from daac.sim.config import LidarConfig, RobotConfig

ROBOT = RobotConfig()
LIDAR = LidarConfig()


def wall_scan(distance: float) -> np.ndarray:
    """Ranges (1, beams) of an endless wall ``distance`` metres ahead, square to the heading."""
    c = np.cos(LIDAR.angles)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, distance / np.maximum(c, 1e-9), np.inf)
    return np.minimum(r, LIDAR.range_max)[None]


WALL = wall_scan(0.6)  # straight on (a1) is forbidden, every turn a2-a5 is allowed
STRAIGHT = np.zeros(1, dtype=np.int64)


def test_the_wall_forbids_straight_only() -> None:
    allowed = Shield(ROBOT, LIDAR).decide(WALL, STRAIGHT).allowed[0]
    assert not allowed[0] and allowed[1:].all()


def test_nearest_runs_the_allowed_action_closest_to_the_pick_and_the_rank_breaks_ties() -> None:
    rank = np.array([[0.0, 1.0, 2.0, 10.0, 0.0]])  # the ranking wants a4, the sharp left turn
    assert Shield(ROBOT, LIDAR).decide(WALL, STRAIGHT, rank).action[0] == 3
    d = Shield(ROBOT, LIDAR, ShieldConfig(nearest=True)).decide(WALL, STRAIGHT, rank)
    # a2 and a3 (v 0.2, |w| 0.2) are equally near a1 (0.4, 0); a4 / a5 are farther
    assert d.override[0] and d.action[0] == 2
    assert Shield(ROBOT, LIDAR, ShieldConfig(nearest=True)).decide(WALL, STRAIGHT).action[0] in (
        1,
        2,
    )


class TwoRankings(Straight):
    """Drives straight; its fused Q prefers a4, its Goal network's Q prefers a2."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        n = len(obs["scan"])
        self.last = {
            "q": np.array([[5.0, 0.0, 1.0, 3.0, 2.0]]).repeat(n, 0),
            "q_g": np.array([[5.0, 3.0, 1.0, 0.0, 2.0]]).repeat(n, 0),
        }
        return super().act(obs)


@pytest.mark.parametrize(("rank", "expected"), [("fused", 3), ("goal", 1)])
def test_rank_goal_orders_the_allowed_actions_by_the_goal_networks_q(
    rank: str, expected: int
) -> None:
    pol = ShieldedPolicy(TwoRankings(), ROBOT, LIDAR, ShieldConfig(rank=rank))
    pol.reset(1)
    act = pol.act({"scan": WALL.astype(np.float32), "goal": np.zeros((1, 2))})
    assert act[0] == expected and pol.last["override"][0]
    assert pol.params["shield_rank_goal"] == float(rank == "goal")


def test_rank_goal_falls_back_to_the_policys_own_ranking() -> None:
    pol = TwoRankings()
    pol.act({"scan": WALL})
    assert np.array_equal(policy_rank(pol, 1, 5, "goal"), pol.last["q_g"])
    del pol.last["q_g"]
    assert np.array_equal(policy_rank(pol, 1, 5, "goal"), pol.last["q"])
    assert policy_rank(Straight(), 1, 5, "goal") is None


def test_an_unknown_rank_is_refused() -> None:
    with pytest.raises(ValueError, match="rank"):
        ShieldConfig(rank="fast")
