"""The single Gymnasium envs: checker, spaces, info, episode ends, determinism, bad input."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import shapely
import yaml
from gymnasium.utils.env_checker import check_env

import daac.envs
from _policies import random_walk
from daac.envs import (
    AVOID_ENV_ID,
    ENV_IDS,
    GOAL_ENV_ID,
    NAV_ENV_ID,
    GoalReachingEnv,
    NavigationEnv,
    ObstacleAvoidanceEnv,
)
from daac.errors import DaacInputError
from daac.sim import constants as C
from daac.sim import kernels as K
from daac.sim.scenario import Episode, ListedScenario
from daac.sim.world import Box, World

AVOID_ID = AVOID_ENV_ID
HAS_RENDER = importlib.util.find_spec("daac.envs.render") is not None
TERMS = ("progress", "time", "reach", "crash", "velocity")
INFO_KEYS = {"pose", "outcome", "goals_reached", "min_range", *(f"reward_{t}" for t in TERMS)}
STRAIGHT, SHARP_LEFT = 0, 3  # Table 1: (0.4, 0) and (0.1, 0.3)
STEP = float(C.ACTIONS[STRAIGHT, 0] * C.DT)  # metres per straight step


def scenario_file(
    folder: Path,
    episodes: list[dict[str, Any]],
    obstacles: list[dict[str, Any]] | None = None,
    **extra: Any,
) -> Path:
    """A small scenario YAML (lidar noise off unless ``lidar`` says otherwise)."""
    doc: dict[str, Any] = {
        "name": "test",
        "world": {"obstacles": obstacles or []},
        "episodes": episodes,
        "lidar": {"noise_std": 0.0},
        **extra,
    }
    path = folder / f"scenario_{len(list(folder.glob('*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def rollout(env: gym.Env, actions: list[int] | np.ndarray) -> list[tuple[Any, ...]]:
    """(obs, reward, terminated, truncated, info) of each step until the episode ends."""
    out = []
    for a in actions:
        step = env.step(int(a))
        out.append(step)
        if step[2] or step[3]:
            break
    return out


# ----------------------------------------------------------------------------- checker, spaces


def check_quietly(env: gym.Env) -> None:
    """check_env, failing on any warning but the unbounded goal distance (d_g in [0, inf))."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    other = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not other


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checker_passes(env_id: str) -> None:
    env = gym.make(env_id)
    check_quietly(env.unwrapped)
    env.close()


@pytest.mark.skipif(not HAS_RENDER, reason="daac.envs.render does not exist yet")
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checker_passes_with_rgb_array_rendering(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    check_quietly(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.dtype == np.uint8
    env.close()


def test_the_ids_users_type() -> None:
    """The public env ids (README, Gymnasium's registry), spelt out once in the tests."""
    assert ENV_IDS == ("daac/GoalReaching-v0", "daac/ObstacleAvoidance-v0", "daac/Navigation-v0")
    assert all(i in gym.registry for i in ENV_IDS)


def test_spaces_and_dtypes() -> None:
    lidar = daac.envs.ObstacleAvoidanceEnv().scenario.lidar
    goal = gym.make(GOAL_ENV_ID)
    avoid = gym.make(AVOID_ENV_ID)
    nav = gym.make(NAV_ENV_ID)
    for env in (goal, avoid, nav):
        assert env.action_space == gym.spaces.Discrete(5)
    g = goal.observation_space
    assert isinstance(g, gym.spaces.Box) and g.shape == (2,) and g.dtype == np.float32
    assert g.low.tolist() == pytest.approx([0.0, -math.pi]) and g.high[0] == np.inf
    assert g.high[1] == pytest.approx(math.pi)
    a = avoid.observation_space
    assert isinstance(a, gym.spaces.Box) and a.shape == (C.LIDAR_BEAMS,) and a.dtype == np.float32
    assert (a.low == np.float32(lidar.range_min)).all()
    assert (a.high == np.float32(lidar.range_max)).all()
    n = nav.observation_space
    assert isinstance(n, gym.spaces.Dict) and set(n.spaces) == {"scan", "goal"}
    assert n["scan"] == a and n["goal"] == g
    for env in (goal, avoid, nav):
        obs, _ = env.reset(seed=1)
        for _ in range(20):
            assert obs in env.observation_space
            for part in obs.values() if isinstance(obs, dict) else [obs]:
                assert part.dtype == np.float32
            obs, *_ = env.step(env.action_space.sample())


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_info_keys_and_reward_terms_sum_to_the_reward(env_id: str) -> None:
    env = gym.make(env_id)
    _, info = env.reset(seed=3)
    assert set(info) >= INFO_KEYS
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(int(rng.integers(5)))
        steps += 1
        assert set(info) >= INFO_KEYS
        assert sum(info[f"reward_{t}"] for t in TERMS) == pytest.approx(reward, abs=1e-12)
        assert info["outcome"] in ("running", "success", "collision", "timeout")
        # gymnasium.make's TimeLimit (spec.max_episode_steps) caps the registered envs; the
        # env itself does not know that cap, so its outcome still reads "running" then
        by_wrapper = truncated and info["steps"] == env.spec.max_episode_steps
        assert (info["outcome"] != "running") == (terminated or truncated) or by_wrapper
        assert info["pose"].shape == (3,) and -math.pi < info["pose"][2] <= math.pi
        assert info["min_range"] == pytest.approx(float(env.unwrapped.core.sim.scan[0].min()))
        if terminated or truncated:
            _, info = env.reset()
    assert steps == 300


# ----------------------------------------------------------------------------- episode ends


@pytest.mark.parametrize("distance", [1.0, STEP + 0.3 + 1e-3, 0.3 + 2 * STEP - 1e-3, 2.5])
def test_goal_reached_within_c_reach_ends_with_r_reach(tmp_path: Path, distance: float) -> None:
    path = scenario_file(tmp_path, [{"start": [0.0, 0.0, 0.0], "goals": [[distance, 0.0]]}])
    env = GoalReachingEnv(path)
    obs, _ = env.reset(seed=0)
    assert obs[0] == pytest.approx(distance)
    steps = rollout(env, [STRAIGHT] * 100)
    x = np.cumsum([STEP] * len(steps))
    expected = next(k for k, xk in enumerate(x, 1) if distance - xk <= C.C_REACH)
    assert len(steps) == expected
    for _, reward, terminated, truncated, info in steps[:-1]:
        assert reward == pytest.approx(C.C_P * STEP - C.C_T_GOAL)
        assert not terminated and not truncated and info["goals_reached"] == 0
    _, reward, terminated, truncated, info = steps[-1]
    assert (reward, terminated, truncated) == (C.R_REACH, True, False)
    assert info["outcome"] == "success" and info["goals_reached"] == 1


def test_goal_reaching_truncates_at_250_steps(tmp_path: Path) -> None:
    path = scenario_file(
        tmp_path, [{"start": [0.0, 0.0, 0.0], "goals": [[20.0, 20.0]]}], max_steps_per_goal=999
    )
    env = GoalReachingEnv(path)
    env.reset(seed=0)
    steps = rollout(env, [SHARP_LEFT] * 1000)  # circling near the start, far from the goal
    assert len(steps) == C.GOAL_MAX_STEPS == 250
    assert not any(s[3] for s in steps[:-1])
    *_, terminated, truncated, info = steps[-1]
    assert truncated and not terminated and info["outcome"] == "timeout"
    assert info["steps"] == 250


def test_obstacle_avoidance_truncates_at_500_steps(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, [{"start": [0.0, 0.0, 0.0], "goals": [[1.0, 1.0]]}])
    env = ObstacleAvoidanceEnv(path)
    env.reset(seed=0)
    steps = rollout(env, [SHARP_LEFT] * 1000)
    assert len(steps) == C.AVOID_MAX_STEPS == 500
    *_, terminated, truncated, info = steps[-1]
    assert truncated and not terminated and info["outcome"] == "timeout"
    v, w = C.ACTIONS[SHARP_LEFT]
    assert steps[0][1] == pytest.approx(v * math.cos(w) * C.DT - C.C_T_AVOID)


@pytest.mark.parametrize("noise_std", [0.0, 0.01])
def test_touching_a_wall_ends_avoidance_with_a_collision(tmp_path: Path, noise_std: float) -> None:
    wall_x, x0 = 1.5, 0.2
    path = scenario_file(
        tmp_path,
        [{"start": [x0, 0.3, 0.0], "goals": [[-1.0, -1.0]]}],
        obstacles=[{"box": {"center": [wall_x + 0.5, 0.0], "size": [1.0, 4.0], "yaw": 0.0}}],
        lidar={"noise_std": noise_std},
    )
    env = ObstacleAvoidanceEnv(path)
    env.reset(seed=0)
    steps = rollout(env, [STRAIGHT] * 100)
    gaps = [wall_x - (x0 + k * STEP) - C.ROBOT_RADIUS for k in range(1, len(steps) + 1)]
    assert len(steps) == next(k for k, g in enumerate(gaps, 1) if g <= 0.0)
    for (*_, info), gap in zip(steps, gaps, strict=True):
        assert info["clearance"] == pytest.approx(min(gap, K.CLEARANCE_CAP), abs=1e-9)
    _, reward, terminated, truncated, info = steps[-1]
    assert (reward, terminated, truncated) == (C.R_CRASH, True, False)
    assert info["outcome"] == "collision" and info["reward_crash"] == C.R_CRASH
    assert all(s[4]["outcome"] == "running" for s in steps[:-1])


def test_a_start_a_hair_beyond_the_radius_is_not_a_collision(tmp_path: Path) -> None:
    x = 1.0 - C.ROBOT_RADIUS - 1e-6  # box face at x = 1
    path = scenario_file(
        tmp_path,
        [{"start": [x, 0.0, math.pi], "goals": [[-1.0, 0.0]]}],
        obstacles=[{"box": {"center": [1.5, 0.0], "size": [1.0, 1.0], "yaw": 0.0}}],
    )
    env = ObstacleAvoidanceEnv(path)
    _, info = env.reset(seed=0)
    assert info["outcome"] == "running" and 0.0 < info["clearance"] < 2e-6
    *_, terminated, _, info = env.step(STRAIGHT)  # backing away from it
    assert not terminated and info["outcome"] == "running"


def test_avoid_training_clearance_is_shapely_distance_minus_radius() -> None:
    env = ObstacleAvoidanceEnv()
    env.reset(seed=4)
    checked = 0
    for *_, info in random_walk(env, 400, seed=1):
        world = env.core.sim.world(0)
        edges = shapely.multilinestrings(world.segments.reshape(-1, 2, 2))
        p = shapely.Point(info["pose"][:2])
        d = shapely.distance(edges, p)
        for cx, cy, r in world.circles:
            d = min(d, math.hypot(p.x - cx, p.y - cy) - r)
        expected = min(d - C.ROBOT_RADIUS, K.CLEARANCE_CAP)
        assert info["clearance"] == pytest.approx(expected, abs=1e-9)
        assert (info["outcome"] == "collision") == (expected <= 0.0)
        checked += 1
    assert checked == 400


def test_navigation_switches_goals_and_ends_after_the_last(tmp_path: Path) -> None:
    goals = [[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
    path = scenario_file(
        tmp_path, [{"start": [0.0, 0.0, 0.0], "goals": goals}], max_steps_per_goal=20
    )
    env = NavigationEnv(path)
    obs, info = env.reset(seed=0)
    assert obs["goal"][0] == pytest.approx(1.0) and info["goals_reached"] == 0
    steps = rollout(env, [STRAIGHT] * 200)
    assert len(steps) > 20  # the step cap counts afresh for each goal
    reached = [s[4]["goals_reached"] for s in steps]
    assert reached == sorted(reached) and reached[-1] == 3
    for k, (obs, reward, terminated, truncated, info) in enumerate(steps):
        x = info["pose"][0]
        g = min(info["goals_reached"], 2)
        assert obs["goal"][0] == pytest.approx(goals[g][0] - x, abs=1e-5)  # the current goal
        if k > 0 and reached[k] > reached[k - 1]:
            assert reward == C.R_REACH
            assert goals[reached[k] - 1][0] - x <= C.C_REACH
        assert terminated == (k == len(steps) - 1) and not truncated
    assert steps[-1][4]["outcome"] == "success"


def test_navigation_times_out_per_goal(tmp_path: Path) -> None:
    path = scenario_file(
        tmp_path, [{"start": [0.0, 0.0, 0.0], "goals": [[5.0, 0.0]]}], max_steps_per_goal=7
    )
    env = NavigationEnv(path)
    env.reset(seed=0)
    steps = rollout(env, [STRAIGHT] * 100)
    assert len(steps) == 7 and steps[-1][3] and steps[-1][4]["outcome"] == "timeout"


# ----------------------------------------------------------------------------- determinism


def trajectory(env: gym.Env, seed: int, n: int = 150) -> list[np.ndarray]:
    """Every observation, reward and pose of ``n`` seeded random steps (resets included)."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(1234)
    out = []
    for _ in range(n):
        flat = np.concatenate(
            [np.ravel(v) for v in (obs.values() if isinstance(obs, dict) else [obs])]
        )
        out.append(np.concatenate([flat.astype(np.float64), info["pose"]]))
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(5)))
        out.append(np.array([reward]))
        if terminated or truncated:
            obs, info = env.reset()
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_trajectory_bit_for_bit(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.unwrapped.scenario.lidar.noise_std > 0.0
    a, b = trajectory(env, 7), trajectory(gym.make(env_id), 7)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = trajectory(env, 8)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=False))


# ----------------------------------------------------------------------------- bad input


def test_a_start_inside_an_obstacle_is_an_error(tmp_path: Path) -> None:
    path = scenario_file(
        tmp_path,
        [{"start": [0.0, 0.0, 0.0], "goals": [[3.0, 0.0]]}],
        obstacles=[{"circle": {"center": [0.1, 0.0], "radius": 0.5}}],
    )
    with pytest.raises(DaacInputError, match=r"episodes\[0\]\.start"):
        GoalReachingEnv(path)
    with pytest.raises(DaacInputError, match=r"episodes\[0\]\.start"):
        gym.make(NAV_ENV_ID, scenario=path)


def test_a_start_touching_an_obstacle_is_an_error_on_reset() -> None:
    """Scenarios built in code skip the file checks; the reset still refuses a collision."""
    world = World(obstacles=(Box((1.0, 0.0), (1.0, 1.0)),))
    ep = Episode(world, (0.5 - C.ROBOT_RADIUS / 2, 0.0, 0.0), ((-2.0, 0.0),))
    sc = ListedScenario(name="touching", world=world, episodes=(ep,))
    env = NavigationEnv(dataclasses.replace(sc, lidar=dataclasses.replace(sc.lidar, noise_std=0)))
    with pytest.raises(DaacInputError, match="collision"):
        env.reset(seed=0)


@pytest.mark.parametrize("action", [5, -1, 1.5, np.float32(2.5), 10**12, np.int64(7)])
@pytest.mark.parametrize("env_cls", [GoalReachingEnv, ObstacleAvoidanceEnv, NavigationEnv])
def test_bad_actions_raise_value_error(env_cls: type[gym.Env], action: Any) -> None:
    env = env_cls()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("action", [0, 4, np.int64(2), np.int32(1), 3.0])
def test_integral_actions_are_accepted(action: Any) -> None:
    env = GoalReachingEnv()
    env.reset(seed=0)
    env.step(action)


@pytest.mark.parametrize("scenario", ["avoid-training", "cluttered-dense"])
def test_lidar_range_is_the_eq18_clip_of_the_full_scan(scenario: str) -> None:
    full = gym.make_vec(
        AVOID_ID, num_envs=4, vectorization_mode="vector_entry_point",
        scenario=scenario, noise_std=0.0,
    )  # fmt: skip
    short = gym.make_vec(
        AVOID_ID, num_envs=4, vectorization_mode="vector_entry_point",
        scenario=scenario, noise_std=0.0, lidar_range=2.0,
    )  # fmt: skip
    assert short.single_observation_space.high.max() == np.float32(2.0)
    a, _ = full.reset(seed=5)
    b, _ = short.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(40):
        np.testing.assert_allclose(b, np.minimum(a, 2.0), atol=1e-6)
        acts = rng.integers(0, 5, size=4)
        a, *_ = full.step(acts)
        b, *_ = short.step(acts)
    assert (a > 2.0).any()  # the comparison was not vacuous


def test_lidar_range_is_validated() -> None:
    with pytest.raises(DaacInputError, match="lidar_range"):
        gym.make(AVOID_ID, lidar_range=5.0)


def test_a_misspelt_env_option_names_the_envs_own_keywords_too() -> None:
    # the env's own keywords (lidar_range, action_set, ...) are in the hint, not only the task's
    with pytest.raises(DaacInputError, match=r"lidar_rnge.*did you mean 'lidar_range'"):
        gym.make(AVOID_ID, lidar_rnge=2.0)
    with pytest.raises(DaacInputError, match=r"action_st.*did you mean 'action_set'"):
        gym.make_vec(AVOID_ID, num_envs=2, vectorization_mode="vector_entry_point", action_st="x")
