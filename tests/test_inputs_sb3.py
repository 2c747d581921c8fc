"""The SB3 VecEnv adapter over the native vector env (issue 11; needs the `bench` extra)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import VecMonitor

from daac.envs import GoalReachingVectorEnv, NavigationVectorEnv
from daac.envs.sb3 import SB3VecEnv


def test_sb3_conventions_at_episode_end() -> None:
    env = SB3VecEnv(GoalReachingVectorEnv(num_envs=3, max_episode_steps=4))
    obs = env.reset()
    assert obs.shape == (3, 2)
    for _ in range(4):
        obs, rewards, dones, infos = env.step(np.array([3, 3, 3]))
    assert dones.all() and rewards.shape == (3,) and obs.shape == (3, 2)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["is_success"] is False
        assert np.asarray(info["terminal_observation"]).shape == (2,)
        assert info["steps"] == 4
    # the returned observation already belongs to the next episode (autoreset)
    assert not np.allclose(obs, np.stack([i["terminal_observation"] for i in infos]))


def test_dict_observations_and_seeding() -> None:
    env = SB3VecEnv(NavigationVectorEnv(num_envs=2, scenario="open-corner"))
    env.seed(7)
    a = env.reset()
    env.seed(7)
    b = env.reset()
    assert set(a) == {"scan", "goal"} and a["scan"].shape[0] == 2
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_sb3_dqn_learns_on_the_batched_env() -> None:
    env = VecMonitor(SB3VecEnv(GoalReachingVectorEnv(num_envs=4, max_episode_steps=20)))
    model = DQN("MlpPolicy", env, learning_starts=16, train_freq=4, seed=0, device="cpu")
    model.learn(total_timesteps=400)
    assert model.num_timesteps >= 400
    assert len(model.ep_info_buffer) > 0 and len(model.ep_success_buffer) > 0
