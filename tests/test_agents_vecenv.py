"""What the env states about itself (input spec, action table) and what networks take from it."""

from __future__ import annotations

import gymnasium
import pytest

from daac.agents.networks import AvoidNet, GoalNet, MLPNet, NavNet, network_spec_for
from daac.agents.vecenv import StatesInputs, action_table, input_spec
from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError
from daac.sim import constants as C


@pytest.mark.parametrize(
    ("env_id", "parts"),
    [
        (GOAL_ENV_ID, {"task", "robot", "goal"}),
        (AVOID_ENV_ID, {"task", "robot", "scan"}),
        (NAV_ENV_ID, {"task", "robot", "goal", "scan"}),
    ],
)
def test_daac_envs_state_their_inputs(env_id: str, parts: set[str]) -> None:
    single = gymnasium.make(env_id, lidar_range=2.0).unwrapped
    native = gymnasium.make_vec(
        env_id, num_envs=2, vectorization_mode="vector_entry_point", lidar_range=2.0
    )
    sync = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="sync", lidar_range=2.0)
    try:
        assert isinstance(single, StatesInputs) and isinstance(native, StatesInputs)
        spec = single.input_spec()
        assert set(spec) == parts
        assert native.input_spec() == spec
        if "scan" in parts:
            assert spec["scan"]["range_max"] == spec["scan"]["range_clip"] == 2.0
            assert spec["scan"]["beams"] == C.LIDAR_BEAMS
        full = input_spec(sync, [0.0], [1.0], env_id)
        assert full["env_id"] == env_id and {k: full[k] for k in parts} == spec
        assert action_table(native, C.NUM_ACTIONS) == C.ACTIONS.tolist()
    finally:
        single.close()
        native.close()
        sync.close()


def test_an_env_that_states_nothing_gets_space_and_scaling_only() -> None:
    envs = gymnasium.make_vec("CartPole-v1", num_envs=1, vectorization_mode="sync")
    try:
        spec = input_spec(envs, [0.0] * 4, [1.0] * 4, "CartPole-v1")
        assert set(spec) == {"env_id", "observation_space", "scaling", "obs_offset", "obs_scale"}
        assert action_table(envs, 2) == [0, 1]
    finally:
        envs.close()


def test_each_network_class_states_what_the_env_fixes() -> None:
    assert MLPNet.env_fields((3, 4), 2) == {"num_actions": 2, "obs_dim": 12}
    assert GoalNet.env_fields((2,), 5) == {"num_actions": 5}
    assert AvoidNet.env_fields((108,), 5) == {"num_actions": 5, "beams": 108}
    assert NavNet.env_fields({"scan": (36,), "goal": (2,)}, 5) == {"num_actions": 5, "beams": 36}
    with pytest.raises(DaacInputError, match="nav network needs a Dict"):
        NavNet.env_fields((38,), 5)
    with pytest.raises(DaacInputError, match="avoid network needs an array"):
        AvoidNet.env_fields({"scan": (36,), "goal": (2,)}, 5)
    with pytest.raises(DaacInputError, match=r"network.beams = 100 but the environment needs 108"):
        network_spec_for({"kind": "avoid", "beams": 100}, (108,), 5)
    spec = network_spec_for({"kind": "nav", "value": [8]}, {"scan": (12,), "goal": (2,)}, 3)
    assert spec == {"kind": "nav", "value": [8], "num_actions": 3, "beams": 12}
