"""The native vector envs: make_vec, SAME_STEP autoreset, agreement with single envs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import daac.envs  # noqa: F401  (registers the ids)
from daac.envs import (
    AVOID_ENV_ID,
    ENV_IDS,
    GOAL_ENV_ID,
    NAV_ENV_ID,
    GoalReachingEnv,
    GoalReachingVectorEnv,
    NavigationEnv,
    NavigationVectorEnv,
    ObstacleAvoidanceVectorEnv,
)
from daac.sim import constants as C

NATIVE = {
    GOAL_ENV_ID: GoalReachingVectorEnv,
    AVOID_ENV_ID: ObstacleAvoidanceVectorEnv,
    NAV_ENV_ID: NavigationVectorEnv,
}
STRAIGHT = 0
STEP = float(C.ACTIONS[STRAIGHT, 0] * C.DT)

# Fixed goals, noise off: every episode the single env and the vector env play is the same.
EPISODES = [
    {"start": [0.0, 0.0, 0.0], "goals": [[1.0, 0.0]]},
    {"start": [0.5, -0.5, 1.0], "goals": [[-1.0, 1.5]]},
    {"start": [-1.0, 1.0, -2.0], "goals": [[1.2, -0.8]]},
    {"start": [1.5, 1.5, 3.0], "goals": [[-0.5, 0.5]]},
]
OBSTACLES = [
    {"circle": {"center": [0.0, 1.2], "radius": 0.3}},
    {"box": {"center": [-1.6, -1.0], "size": [0.4, 1.2], "yaw": 0.3}},
    {"wall": {"from": [2.2, -2.0], "to": [2.2, 0.5], "thickness": 0.1}},
]


def scenario_file(tmp_path: Path, episodes: list[dict[str, Any]], **world: Any) -> Path:
    doc = {
        "name": "fixed",
        "world": {"bounds": [-3.0, -3.0, 3.0, 3.0], **world},
        "episodes": episodes,
        "lidar": {"noise_std": 0.0},
        "max_steps_per_goal": 60,
    }
    path = tmp_path / "fixed.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def obs_rows(obs: Any, i: int) -> np.ndarray:
    """Row ``i`` of a batched observation as one flat array (Dict spaces concatenated)."""
    parts = [obs[k][i] for k in sorted(obs)] if isinstance(obs, dict) else [obs[i]]
    return np.concatenate([np.ravel(p) for p in parts])


def flat(obs: Any) -> np.ndarray:
    parts = [obs[k] for k in sorted(obs)] if isinstance(obs, dict) else [obs]
    return np.concatenate([np.ravel(p) for p in parts])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_returns_the_native_class(env_id: str) -> None:
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, NATIVE[env_id])
    assert not isinstance(venv.unwrapped, SyncVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    single = gym.make(env_id)
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.action_space == gym.spaces.MultiDiscrete([5, 5, 5])
    obs, info = venv.reset(seed=0)
    assert obs in venv.observation_space
    assert info["pose"].shape == (3, 3)
    obs, rewards, terminated, truncated, info = venv.step(venv.action_space.sample())
    assert obs in venv.observation_space
    assert rewards.shape == terminated.shape == truncated.shape == (3,)
    assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
    terms = ("progress", "time", "reach", "crash", "velocity")
    np.testing.assert_allclose(sum(info[f"reward_{t}"] for t in terms), rewards, atol=1e-12)


def test_same_step_autoreset(tmp_path: Path) -> None:
    """Robot 0 drives straight to its goal; robot 1 circles. On robot 0's last step
    final_obs/final_info hold that step; obs is the first of its next episode."""
    path = scenario_file(tmp_path, EPISODES[:1])
    venv = GoalReachingVectorEnv(2, scenario=path)
    first, _ = venv.reset(seed=0)
    single = GoalReachingEnv(path)
    single.reset(seed=0)
    actions = np.array([STRAIGHT, 3])
    k = 0
    while k < 100:
        k += 1
        s_obs, s_reward, s_term, *_ = single.step(STRAIGHT)
        obs, rewards, terminated, truncated, info = venv.step(actions)
        assert rewards[0] == s_reward and terminated[0] == s_term and not truncated.any()
        if s_term:
            break
        assert "final_obs" not in info
        np.testing.assert_array_equal(obs[0], s_obs)
    assert k == next(k for k in range(1, 100) if 1.0 - k * STEP <= C.C_REACH)
    assert terminated.tolist() == [True, False] and rewards[0] == C.R_REACH
    assert info["_final_obs"].tolist() == [True, False]
    assert info["_final_info"].tolist() == [True, False]
    np.testing.assert_array_equal(info["final_obs"][0], s_obs)
    assert info["final_info"]["outcome"][0] == "success"
    assert info["final_info"]["goals_reached"][0] == 1
    assert info["final_info"]["episode_return"][0] == pytest.approx(
        (k - 1) * (C.C_P * STEP - C.C_T_GOAL) + C.R_REACH
    )
    np.testing.assert_array_equal(obs[0], first[0])  # the new episode's first observation
    assert info["outcome"][0] == "running" and info["goals_reached"][0] == 0
    np.testing.assert_array_equal(info["pose"][0], [0.0, 0.0, 0.0])
    obs, *_ = venv.step(actions)  # and the new episode goes on from its start
    assert obs[0, 0] == pytest.approx(1.0 - STEP)


def run_vector(
    venv: gym.vector.VectorEnv, actions: np.ndarray, episodes: list[int] | None = None
) -> tuple[np.ndarray, ...]:
    """Observations (T+1, N, ...), rewards, dones and poses of scripted steps; after an
    episode ends a slot's row is its final observation (from ``final_obs``)."""
    opts = {"episodes": episodes} if episodes is not None else None
    obs, info = venv.reset(seed=0, options=opts)
    n = venv.num_envs
    rows = [[obs_rows(obs, i) for i in range(n)]]
    rewards, dones, poses = [], [], [info["pose"]]
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        done = term | trunc
        last = info["final_obs"] if done.any() else obs
        rows.append([obs_rows(last if done[i] else obs, i) for i in range(n)])
        rewards.append(r)
        dones.append(done)
        poses.append(info["final_info"]["pose"] if done.any() else info["pose"])
    return np.array(rows), np.array(rewards), np.array(dones), np.array(poses)


def run_single(env: gym.Env, actions: np.ndarray, episode: int) -> tuple[np.ndarray, ...]:
    obs, info = env.reset(seed=0, options={"episode": episode})
    rows, rewards, dones, poses = [flat(obs)], [], [], [info["pose"]]
    for a in actions:
        obs, r, term, trunc, info = env.step(int(a))
        rows.append(flat(obs))
        rewards.append(r)
        dones.append(term or trunc)
        poses.append(info["pose"])
        if term or trunc:
            break
    return np.array(rows), np.array(rewards), np.array(dones), np.array(poses)


@pytest.mark.parametrize(
    ("vector_cls", "single_cls", "world"),
    [
        (GoalReachingVectorEnv, GoalReachingEnv, {}),
        (NavigationVectorEnv, NavigationEnv, {"obstacles": OBSTACLES}),
    ],
    ids=["goal", "navigation"],
)
def test_vector_env_plays_the_same_episodes_as_single_envs(
    tmp_path: Path, vector_cls: type, single_cls: type, world: dict[str, Any]
) -> None:
    path = scenario_file(tmp_path, EPISODES, **world)
    n = 8
    episodes = [i % len(EPISODES) for i in range(n)]
    actions = np.random.default_rng(0).integers(5, size=(80, n))
    actions[:, 0] = STRAIGHT  # slot 0 reaches its goal
    v_obs, v_rew, v_done, v_pose = run_vector(vector_cls(n, scenario=path), actions, episodes)
    ended = 0
    for i in range(n):
        s_obs, s_rew, s_done, s_pose = run_single(single_cls(path), actions[:, i], episodes[i])
        t = len(s_rew)
        np.testing.assert_array_equal(v_obs[: t + 1, i], s_obs)
        np.testing.assert_array_equal(v_rew[:t, i], s_rew)
        np.testing.assert_array_equal(v_done[:t, i], s_done)
        np.testing.assert_array_equal(v_pose[: t + 1, i], s_pose)
        ended += bool(s_done[-1])
    assert ended >= 1


@pytest.mark.parametrize("parallel", [False, True])
def test_batch_of_1_and_batch_of_64_agree(tmp_path: Path, parallel: bool) -> None:
    path = scenario_file(tmp_path, EPISODES[:1], obstacles=OBSTACLES)
    n = 64
    actions = np.random.default_rng(1).integers(5, size=(60, n))
    big = run_vector(NavigationVectorEnv(n, scenario=path, parallel=parallel), actions)
    for i in range(0, n, 3):
        one = run_vector(NavigationVectorEnv(1, scenario=path), actions[:, i : i + 1])
        for a, b in zip(big, one, strict=True):
            np.testing.assert_array_equal(a[:, i], b[:, 0])
    assert big[2].any()  # some episodes ended (and were reset) on the way


def vector_trajectory(env_id: str, seed: int, n: int = 8, steps: int = 200) -> list[np.ndarray]:
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=seed)
    rng = np.random.default_rng(99)
    out = [flat(obs), info["pose"].ravel()]
    for _ in range(steps):
        obs, r, term, trunc, info = venv.step(rng.integers(5, size=n))
        out += [flat(obs), r, term, trunc, info["pose"].ravel()]
        if "final_obs" in info:
            out.append(flat(info["final_obs"]))
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_env_same_seed_same_trajectory_bit_for_bit(env_id: str) -> None:
    a, b = vector_trajectory(env_id, 5), vector_trajectory(env_id, 5)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = vector_trajectory(env_id, 6)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=False))


@pytest.mark.parametrize(
    "actions",
    [np.array([0, 1]), np.array([0, 1, 5]), np.array([-1, 0, 0]), np.array([0.0, 1.0, 2.0]), 1],
)
def test_vector_env_rejects_bad_actions(actions: Any) -> None:
    venv = GoalReachingVectorEnv(3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        venv.step(actions)


def test_vector_env_does_not_render() -> None:
    with pytest.raises(ValueError, match="render"):
        GoalReachingVectorEnv(2, render_mode="rgb_array")
