"""The paper's rewards: eq. (10) and (12) on hand-made cases, and as the envs pay them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from _policies import random_walk
from daac.envs import GoalReachingEnv, NavigationEnv, ObstacleAvoidanceEnv
from daac.envs.rewards import reward_eq10, reward_eq12, reward_navigation
from daac.sim import constants as C

PAPER_10 = (C.C_REACH, C.R_REACH, C.C_P, C.C_T_GOAL)
PAPER_12 = (C.R_CRASH, C.C_T_AVOID)


@pytest.mark.parametrize(
    ("d_prev", "d_now", "expected"),
    [
        (2.0, 1.5, 2.0 * 0.5 - 0.01),  # closer by 0.5 m
        (1.0, 1.2, 2.0 * -0.2 - 0.01),  # farther by 0.2 m
        (1.0, 1.0, -0.01),  # no progress: the time cost only
        (0.5, 0.3, 10.0),  # exactly c_reach: reached
        (0.5, 0.1, 10.0),
        (0.5, 0.3 + 1e-9, 2.0 * (0.2 - 1e-9) - 0.01),  # just outside
    ],
)
def test_eq10_hand_made(d_prev: float, d_now: float, expected: float) -> None:
    assert reward_eq10(d_prev, d_now, *PAPER_10) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    ("crashed", "v", "w", "expected"),
    [
        (True, 0.4, 0.0, -10.0),
        (False, 0.4, 0.0, 0.4 * 0.2 - 0.01),
        (False, 0.2, 0.2, 0.2 * math.cos(0.2) * 0.2 - 0.01),
        (False, 0.1, -0.3, 0.1 * math.cos(-0.3) * 0.2 - 0.01),
        (False, 0.0, 0.0, -0.01),
    ],
)
def test_eq12_hand_made(crashed: bool, v: float, w: float, expected: float) -> None:
    assert reward_eq12(crashed, v, w, C.DT, *PAPER_12) == pytest.approx(expected, abs=1e-12)


distances = st.floats(0.0, 20.0)


@settings(deadline=None)
@given(d_prev=distances, d_now=distances, crashed=st.booleans())
def test_navigation_reward_is_eq10_plus_the_crash_term(
    d_prev: float, d_now: float, crashed: bool
) -> None:
    r = reward_navigation(d_prev, d_now, crashed, *PAPER_10, C.R_CRASH)
    assert r == reward_eq10(d_prev, d_now, *PAPER_10) + (C.R_CRASH if crashed else 0.0)


@settings(deadline=None)
@given(d_prev=distances, d_now=distances)
def test_eq10_pays_progress_outside_c_reach(d_prev: float, d_now: float) -> None:
    r = reward_eq10(d_prev, d_now, *PAPER_10)
    if d_now <= C.C_REACH:
        assert r == C.R_REACH
    else:
        assert r == pytest.approx(C.C_P * (d_prev - d_now) - C.C_T_GOAL, abs=1e-12)


def write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_goal_env_pays_eq10_on_every_step(tmp_path: Path) -> None:
    goal = (2.0, 1.5)
    path = write(
        tmp_path,
        {"name": "t", "episodes": [{"start": [0.0, 0.0, 0.5], "goals": [list(goal)]}]},
    )
    env = GoalReachingEnv(path, noise_std=0.0)
    _, info = env.reset(seed=0)
    d_prev = math.dist(info["pose"][:2], goal)
    rng = np.random.default_rng(5)
    for _ in range(250):
        _, reward, terminated, truncated, info = env.step(int(rng.integers(5)))
        d_now = math.dist(info["pose"][:2], goal)
        assert reward == pytest.approx(reward_eq10(d_prev, d_now, *PAPER_10), abs=1e-12)
        d_prev = d_now
        if terminated or truncated:
            break


def test_avoid_env_pays_eq12_on_every_step() -> None:
    env = ObstacleAvoidanceEnv()
    env.reset(seed=2)
    crashes = 0
    for a, reward, _, info in random_walk(env, 600, seed=6):
        crashed = info["outcome"] == "collision"
        v, w = C.ACTIONS[a]
        assert reward == pytest.approx(reward_eq12(crashed, v, w, C.DT, *PAPER_12), abs=1e-12)
        crashes += crashed
    assert crashes > 0


def test_navigation_env_adds_the_crash_to_eq10(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        {
            "name": "t",
            "world": {"obstacles": [{"circle": {"center": [1.0, 0.0], "radius": 0.3}}]},
            "episodes": [{"start": [0.0, 0.0, 0.0], "goals": [[3.0, 0.0]]}],
        },
    )
    env = NavigationEnv(path, noise_std=0.0)
    _, info = env.reset(seed=0)
    d_prev = math.dist(info["pose"][:2], (3.0, 0.0))
    while True:
        _, reward, terminated, _, info = env.step(0)
        d_now = math.dist(info["pose"][:2], (3.0, 0.0))
        crashed = info["outcome"] == "collision"
        expected = reward_navigation(d_prev, d_now, crashed, *PAPER_10, C.R_CRASH)
        assert reward == pytest.approx(expected, abs=1e-12)
        d_prev = d_now
        if terminated:
            break
    assert crashed and info["reward_crash"] == C.R_CRASH


@pytest.mark.parametrize("weight", [1.0, 2.0, 0.5])
def test_eq12_motion_weight_scales_the_motion_term_only(weight: float) -> None:
    for crashed, v, w in [
        (False, 0.4, 0.0),
        (False, 0.1, 0.3),
        (False, 0.0, 0.6),
        (True, 0.4, 0.0),
    ]:
        expected = C.R_CRASH if crashed else weight * v * math.cos(w) * C.DT - C.C_T_AVOID
        got = reward_eq12(crashed, v, w, C.DT, *PAPER_12, weight)
        assert got == pytest.approx(expected, abs=1e-12)
    assert reward_eq12(False, 0.4, 0.0, C.DT, *PAPER_12) == reward_eq12(
        False, 0.4, 0.0, C.DT, *PAPER_12, C.MOTION_WEIGHT
    )  # the default weight is eq. (12) as written


def test_avoid_env_pays_the_weighted_motion_term() -> None:
    """The fused kernel pays motion_weight * v cos(w) dt - c_t, stop and spins included."""
    env = ObstacleAvoidanceEnv(action_set="spin-stop", motion_weight=2.0)
    env.reset(seed=3)
    table = env.scenario.robot.actions
    seen_zero_v = False
    for a, reward, _, info in random_walk(env, 300, seed=4):
        crashed = info["outcome"] == "collision"
        v, w = table[a]
        seen_zero_v |= v == 0.0 and not crashed
        want = reward_eq12(crashed, v, w, C.DT, *PAPER_12, 2.0)
        assert reward == pytest.approx(want, abs=1e-12)
    assert seen_zero_v  # stop / in-place turns were paid too


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "2", True, None])
def test_a_bad_motion_weight_is_one_clear_error(bad: object) -> None:
    from daac.errors import DaacInputError

    with pytest.raises(DaacInputError, match="motion_weight"):
        ObstacleAvoidanceEnv(motion_weight=bad)
