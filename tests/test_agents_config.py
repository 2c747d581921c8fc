"""DQN config: Table 2 presets, dict round trip, unknown keys, epsilon schedule."""

from __future__ import annotations

import json

import pytest

from daac.agents.config import PRESETS, DQNConfig, config_from_dict, to_dict
from daac.errors import DaacInputError


@pytest.mark.parametrize(
    ("name", "memory", "max_steps", "episodes"),
    [("paper_goal", 10000, 250, 6000), ("paper_avoid", 30000, 500, 3000)],
)
def test_paper_presets_are_table_2(name: str, memory: int, max_steps: int, episodes: int) -> None:
    c = PRESETS[name]
    assert (c.epsilon_start, c.epsilon_end) == (1.0, 0.01)
    assert c.learning_rate == 1e-5 and c.gamma == 0.99
    assert (c.buffer_size, c.max_episode_steps, c.total_episodes) == (memory, max_steps, episodes)
    assert c.double_dqn is False and c.loss == "mse"
    assert c.network["kind"] == name.split("_")[1]


def test_fast_presets_keep_the_task_and_network() -> None:
    for task in ("goal", "avoid"):
        fast, paper = PRESETS[f"fast_{task}"], PRESETS[f"paper_{task}"]
        assert fast.env_id == paper.env_id
        # same network kind and trunk; fast_avoid narrows the streams (864 -> 128)
        assert fast.network["kind"] == paper.network["kind"]
        assert fast.network.get("convs") == paper.network.get("convs")
        assert fast.gamma == paper.gamma and fast.max_episode_steps == paper.max_episode_steps
        assert fast.num_envs > 1 and fast.learning_rate > paper.learning_rate


@pytest.mark.parametrize("name", list(PRESETS))
def test_dict_round_trip(name: str) -> None:
    c = PRESETS[name]
    d = json.loads(json.dumps(to_dict(c)))
    assert config_from_dict(d) == c


def test_unknown_key_names_the_nearest_field() -> None:
    with pytest.raises(DaacInputError, match="did you mean 'learning_rate'") as info:
        config_from_dict({"learning_rat": 1e-3}, file="train.yaml")
    assert "train.yaml" in str(info.value)


def test_wrong_types_and_values() -> None:
    with pytest.raises(DaacInputError, match="num_envs"):
        config_from_dict({"num_envs": "8"})
    with pytest.raises(DaacInputError, match="num_envs"):
        config_from_dict({"num_envs": 0})
    with pytest.raises(DaacInputError, match="did you mean 'huber'"):
        config_from_dict({"loss": "hubber"})
    with pytest.raises(DaacInputError, match="did you mean 'fast_goal'"):
        config_from_dict({}, base="fast_gaol")
    assert config_from_dict({"learning_rate": 1}).learning_rate == 1.0
    assert config_from_dict({"max_grad_norm": None}, base="fast_goal").max_grad_norm is None


@pytest.mark.parametrize("schedule", ["linear", "exponential"])
def test_epsilon_schedule_endpoints(schedule: str) -> None:
    c = DQNConfig(total_episodes=1000, exploration_fraction=0.25, epsilon_schedule=schedule)
    assert c.epsilon(0) == 1.0
    assert c.epsilon(250) == pytest.approx(0.01)
    assert c.epsilon(251) == 0.01 and c.epsilon(10**6) == 0.01
    mid = c.epsilon(125)
    assert 0.01 < mid < 1.0
    assert mid == pytest.approx(0.505 if schedule == "linear" else 0.1)
    values = [c.epsilon(e) for e in range(0, 300, 10)]
    assert values == sorted(values, reverse=True)


def test_epsilon_by_env_steps() -> None:
    c = DQNConfig(exploration_steps=1000)
    assert c.epsilon(10**6, 0) == 1.0
    assert c.epsilon(0, 500) == pytest.approx(0.505)
    assert c.epsilon(0, 1000) == 0.01


def test_zero_exploration_fraction_is_greedy_at_once() -> None:
    assert DQNConfig(exploration_fraction=0.0).epsilon(0) == 0.01
