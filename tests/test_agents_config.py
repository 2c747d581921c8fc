"""DQN config: Table 2 presets, dict round trip, unknown keys, epsilon schedule."""

from __future__ import annotations

import dataclasses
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


@pytest.mark.parametrize(
    ("data", "field", "expected"),
    [
        ({"num_envs": True}, "num_envs", "a whole number"),  # a bool is not an integer
        ({"batch_size": 32.0}, "batch_size", "a whole number"),
        ({"learning_rate": "3e-4"}, "learning_rate", "a number"),  # YAML 1.1 reads 3e-4 as text
        ({"double_dqn": 1}, "double_dqn", "true or false"),
        ({"network": None}, "network", "a mapping"),
        ({"max_episode_steps": 0}, "max_episode_steps", ">= 1 or null"),
        ({"gamma": 1.5}, "gamma", "in [0, 1]"),
        ({"tau": 0.0}, "tau", "in (0, 1]"),
        ({"max_grad_norm": -1.0}, "max_grad_norm", "> 0 or null"),
        ({"learning_rate": float("nan")}, "learning_rate", "> 0"),
        ({"optimizer_impl": "fusd"}, "optimizer_impl", "fused | foreach | for-loop"),
        ({"buffer_size": 16}, "buffer_size", ">= batch_size, num_envs"),
        ({"network": {"beams": 3}}, "network", "a dict with 'kind'"),
    ],
)
def test_each_bad_field_is_one_daac_error(data: dict, field: str, expected: str) -> None:
    with pytest.raises(DaacInputError) as info:
        config_from_dict(data, file="train.yaml")
    err = info.value
    assert (err.file, err.field, err.expected) == ("train.yaml", field, expected)


def test_constructor_and_replace_raise_daac_errors() -> None:
    with pytest.raises(DaacInputError, match="did you mean 'seek_prob'") as info:
        DQNConfig(seek_pro=0.5)  # type: ignore[call-arg]
    assert info.value.field == "seek_pro"
    with pytest.raises(DaacInputError, match="epsilon_end") as info:
        dataclasses.replace(PRESETS["fast_goal"], epsilon_end=2.0)
    assert info.value.expected == "in [0, 1]"
    c = dataclasses.replace(PRESETS["fast_goal"], gamma=1)  # an int where a float goes
    assert isinstance(c.gamma, float) and c.gamma == 1.0


@pytest.mark.parametrize(
    ("preset", "network", "expected"),
    [
        ("fast_goal", {"kind": "avoid"}, "'goal' | 'mlp' for daac/GoalReaching-v0"),
        ("pqn_goal", {"kind": "avoid"}, "'goal' | 'mlp' for daac/GoalReaching-v0"),
        ("fast_goal", {"kind": "nav"}, "'goal' | 'mlp' for daac/GoalReaching-v0"),
        ("fast_avoid", {"kind": "goal"}, "'avoid' | 'mlp' for daac/ObstacleAvoidance-v0"),
        ("pqn_avoid", {"kind": "nav"}, "'avoid' | 'mlp' for daac/ObstacleAvoidance-v0"),
        ("fast_e2e", {"kind": "avoid"}, "'nav' for daac/Navigation-v0"),
        ("fast_e2e", {"kind": "mlp"}, "'nav' for daac/Navigation-v0"),
    ],
)
def test_a_network_kind_the_env_cannot_feed_is_refused(
    preset: str, network: dict, expected: str
) -> None:
    """A goal config with kind avoid used to build a conv net over the 2 goal inputs."""
    from daac.agents.pqn_config import PQN_PRESETS, pqn_config_from_dict

    build = pqn_config_from_dict if preset in PQN_PRESETS else config_from_dict
    with pytest.raises(DaacInputError) as err:
        build({"network": network}, base=preset, file="my.yaml")
    assert str(err.value) == (
        f"my.yaml: network.kind: invalid value {network['kind']!r} (expected {expected})"
    )
    assert (err.value.file, err.value.field) == ("my.yaml", "network.kind")


def test_kind_checks_hold_without_a_file_and_leave_other_envs_alone() -> None:
    with pytest.raises(DaacInputError, match=r"^network\.kind: invalid value 'avoid'"):
        DQNConfig(network={"kind": "avoid"})  # the default env is the Goal env
    with pytest.raises(DaacInputError, match=r"network\.kind"):
        dataclasses.replace(PRESETS["fast_avoid"], env_id="daac/GoalReaching-v0")
    assert DQNConfig(network={"kind": "mlp"}).network == {"kind": "mlp"}  # a generic MLP fits
    assert DQNConfig(env_id="CartPole-v1", network={"kind": "avoid"}).network["kind"] == "avoid"


def test_a_skill_trains_its_own_network_kind() -> None:
    """``daac train`` / ``daac sweep``: an MLP fits the Goal env but is not the goal skill."""
    from daac.agents.launch import build_config

    with pytest.raises(DaacInputError) as err:
        build_config("goal", "pqn_goal", {"network": {"kind": "mlp"}}, file="s.yaml")
    assert (err.value.file, err.value.field, err.value.expected) == (
        "s.yaml",
        "network.kind",
        "'goal'",
    )
    bad = r"^preset: the run in r trains daac/GoalReaching-v0, not the avoid skill \(expected a"
    goal_run = {"env_id": "daac/GoalReaching-v0", "network": {"kind": "goal"}}
    with pytest.raises(DaacInputError, match=bad + r" preset of the skill: fast_avoid, fast_avo"):
        build_config("avoid", "fast_avoid", goal_run, origin="the run in r")
    assert build_config("e2e", None, {}).network["kind"] == "nav"
