"""Action sets as a config value: names, malformed tables, envs, checkpoints that must match."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import daac.envs  # noqa: F401  (registers the envs)
from daac.agents.checkpoint import load_checkpoint, save_checkpoint
from daac.agents.config import PRESETS
from daac.agents.networks import GoalNet
from daac.errors import DaacInputError
from daac.eval.factory import make_policy
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS, TABLE1, action_set_name, action_table
from daac.sim.config import RobotConfig


def test_named_sets_and_tables() -> None:
    assert action_table("table1") == TABLE1 == RobotConfig().actions
    spin = action_table("spin-stop")
    assert spin[:5] == TABLE1  # a Table 1 network's actions stay valid in it
    assert (0.0, 0.0) in spin and any(v == 0 and w != 0 for v, w in spin)
    assert action_table([[0.3, 0.0], [0.0, 1.0]]) == ((0.3, 0.0), (0.0, 1.0))
    assert action_set_name(spin) == "spin-stop" and action_set_name([[1.0, 1.0]]) is None


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("spin-stp", "did you mean 'spin-stop'"),
        ([[0.1]], "malformed action set"),
        ([], "malformed action set"),
        ([[0.1, float("nan")]], "malformed action set"),
        ([["fast", 0.0]], "malformed action set"),
        (3, "malformed action set"),
    ],
)
def test_unknown_or_malformed_action_set_is_one_clear_error(spec: object, match: str) -> None:
    with pytest.raises(DaacInputError, match=match) as e:
        gym.make("daac/GoalReaching-v0", action_set=spec)
    assert "action_set" in str(e.value)


def test_envs_take_the_action_set() -> None:
    env = gym.make("daac/ObstacleAvoidance-v0", action_set="spin-stop")
    assert env.action_space.n == len(ACTION_SETS["spin-stop"])
    env.reset(seed=0)
    pose = env.unwrapped.core.sim.pose[0].copy()
    env.step(5)  # stop
    assert np.allclose(env.unwrapped.core.sim.pose[0], pose)
    vec = gym.make_vec(
        "daac/GoalReaching-v0", num_envs=2, vectorization_mode="vector_entry_point",
        action_set="spin-stop",
    )  # fmt: skip
    assert vec.single_action_space.n == 8
    assert PRESETS["fast_goal_spin"].env_kwargs["action_set"] == "spin-stop"
    assert PRESETS["fast_goal"].env_kwargs.get("action_set") is None  # paper presets: Table 1


def test_checkpoint_of_another_action_table_is_refused_naming_both(tmp_path: Path) -> None:
    spin = np.asarray(ACTION_SETS["spin-stop"])
    save_checkpoint(tmp_path / "g", GoalNet(num_actions=8), {"actions": spin})
    load_checkpoint(tmp_path / "g", expect_actions=spin)  # the same table loads
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(tmp_path / "g", expect_actions=C.ACTIONS)
    msg = str(e.value)
    assert "model.json" in msg and "actions" in msg
    assert "(0, 0.6)" in msg and "(0.1, -0.3)]" in msg  # the checkpoint's table and the env's
    # the shipped Table 1 skills refuse to drive a spin-stop robot
    with pytest.raises(DaacInputError, match="differs from the env's"):
        make_policy("daac", robot=RobotConfig(actions=ACTION_SETS["spin-stop"]))


class Stopper:
    """Declares the spin-stop robot and always stops (action 5)."""

    name = "stopper"
    actions = ACTION_SETS["spin-stop"]

    def __init__(self) -> None:
        self.last: dict[str, np.ndarray] = {}

    def reset(self, num: int) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(len(obs["scan"]), 5, dtype=np.int64)


def test_the_runner_drives_the_robot_the_policy_declares() -> None:
    from daac.eval.runner import run_episodes

    (r,) = run_episodes("open-corner", Stopper(), episodes=1, record=True)
    assert r.outcome == "timeout" and r.path_length == 0.0  # stopped in place, no crash
    assert r.trace is not None and np.allclose(r.trace.pose[-1], r.trace.pose[0])
