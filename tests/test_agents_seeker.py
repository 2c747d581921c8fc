"""Waypoint-seeking exploration: geometry, waypoint renewal, the behaviour mix, resume."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import safetensors.torch
import torch

from daac.agents.config import PRESETS, DQNConfig
from daac.agents.dqn import TrainProgress, _Trainer, train
from daac.agents.pretrained import load_weights
from daac.agents.seeker import WaypointSeeker, goal_obs
from daac.errors import DaacInputError


def test_goal_obs_is_distance_and_bearing_in_the_robot_frame() -> None:
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, np.pi / 2], [0.0, 0.0, np.pi]])
    way = np.array([[0.0, 2.0], [2.0, 1.0], [1.0, 0.0]])
    obs = goal_obs(pose, way)
    np.testing.assert_allclose(obs[:, 0], [2.0, 1.0, 1.0])
    np.testing.assert_allclose(np.abs(obs[:, 1]), [np.pi / 2, np.pi / 2, np.pi], atol=1e-12)
    assert obs[0, 1] > 0 and obs[1, 1] < 0  # left of the heading is positive


def test_waypoints_are_renewed_only_when_reached_or_the_episode_ends() -> None:
    seeker = WaypointSeeker(load_weights("goal")[0], half_extent=3.0, reach=0.5)
    rng = np.random.default_rng(0)
    seeker.reset(3, rng)
    before = seeker.waypoints.copy()
    assert (np.abs(before) <= 3.0).all()
    pose = np.zeros((3, 3))
    pose[0, :2] = before[0] + 0.1  # reached
    pose[1, :2] = before[1] + 2.0  # far away
    pose[2, :2] = before[2] + 2.0  # far away, but its episode ended
    seeker.update(pose, np.array([False, False, True]), rng)
    assert not np.allclose(seeker.waypoints[0], before[0])
    np.testing.assert_array_equal(seeker.waypoints[1], before[1])
    assert not np.allclose(seeker.waypoints[2], before[2])


def _config(base: str = "fast_avoid", **kw: object) -> DQNConfig:
    """A tiny run of preset ``base`` with waypoint seeking (also test_agents_partner's)."""
    return dataclasses.replace(
        PRESETS[base],
        num_envs=4,
        buffer_size=4000,
        learning_starts=200,
        exploration_steps=400,
        network={"kind": "avoid", "value": [16], "advantage": [16]},
        max_env_steps=1600,
        checkpoint_every_updates=100,
        log_every_updates=50,
        **{"seek_prob": 0.5, **kw},
    )


def test_seek_prob_one_drives_with_the_goal_network(tmp_path: Path) -> None:
    cfg = _config(seek_prob=1.0)
    trainer = _Trainer(cfg, tmp_path / "run", resume=False, progress=False)
    try:
        assert trainer.seeker is not None
        for _ in range(30):
            expected = trainer.seeker.actions(trainer.pose)
            np.testing.assert_array_equal(trainer.select_actions(0.0), expected)
            trainer.step()
        # epsilon-random actions still take precedence over seeking: uniform, so
        # they agree with the seeker about 1 time in 5
        seek = trainer.seeker.actions(trainer.pose)
        same = np.mean([trainer.select_actions(1.0) == seek for _ in range(100)])
        assert 0.1 < same < 0.35
    finally:
        trainer.close()


def test_seek_prob_is_validated() -> None:
    with pytest.raises(DaacInputError, match="seek_prob"):
        DQNConfig(seek_prob=1.5)


@pytest.mark.parametrize("preset", ["fast_goal", "fast_e2e", "pqn_goal"])
def test_seek_prob_is_refused_off_the_avoidance_env(preset: str) -> None:
    """The DQN trainer used to mix the shipped Goal network into a Goal or e2e run's
    behaviour; the rule is the PQN config's (one check, daac.agents.network_fit)."""
    from daac.agents.launch import build_config

    with pytest.raises(DaacInputError) as err:
        build_config(preset.split("_")[1], preset, {"seek_prob": 0.5})
    assert str(err.value) == (
        "seek_prob: invalid value 0.5 (expected 0 off daac/ObstacleAvoidance-v0)"
    )


@pytest.mark.parametrize("name", ["gaol", "avoid", "e2e"])
def test_seek_weights_must_name_a_shipped_goal_network(name: str) -> None:
    """An avoid network as the seeker used to fail deep in torch at the first step."""
    from daac.agents.config import config_from_dict

    with pytest.raises(DaacInputError) as err:
        config_from_dict({"seek_weights": name}, base="fast_avoid_seek", file="c.yaml")
    assert str(err.value) == (
        f"c.yaml: seek_weights: invalid value {name!r}"
        " (expected a shipped Goal network: goal | goal-spin)"
    )


def test_the_seekers_actions_must_begin_the_envs() -> None:
    """goal-spin's 8 actions in a Table 1 env would pick moves the env does not have;
    the Table 1 goal network in a spin-stop env picks its first five (the shipped recipe)."""
    from daac.agents.seeker import load_seeker
    from daac.sim.action_sets import ACTION_SETS

    table1, spin = ACTION_SETS["table1"], ACTION_SETS["spin-stop"]
    with pytest.raises(DaacInputError, match=r"^seek_weights: the Goal network 'goal-spin' dri"):
        load_seeker("goal-spin", table1, 3.0, 0.5)
    assert load_seeker("goal", spin, 3.0, 0.5).net.num_actions == 5
    assert load_seeker("goal-spin", spin, 3.0, 0.5).net.num_actions == 8
    with pytest.raises(DaacInputError, match=r"seek_weights: 'avoid' is an avoid network"):
        load_seeker("avoid", table1, 3.0, 0.5)
    with pytest.raises(DaacInputError, match=r"seek_prob: the env has no \(v, w\) action table"):
        load_seeker("goal", [0, 1], 3.0, 0.5)


class _Kill(Exception):
    pass


@pytest.mark.parametrize("target", ["greedy", "composed"])
def test_resume_with_seeking_equals_straight_run(tmp_path: Path, target: str) -> None:
    """Also with composed targets (daac.agents.partner), whose replay rows are dicts."""
    cfg = _config(seek_target=target)
    straight = train(cfg, tmp_path / "straight", progress=False)

    def kill(p: TrainProgress) -> None:
        if p.updates >= 250:  # between checkpoints 200 and 300
            raise _Kill

    run = tmp_path / "killed"
    with pytest.raises(_Kill):
        train(cfg, run, progress=False, callback=kill)
    resumed = train(cfg, run, resume=True, progress=False)
    assert (resumed.env_steps, resumed.updates) == (straight.env_steps, straight.updates)

    def weights(d: Path) -> dict[str, torch.Tensor]:
        return safetensors.torch.load((d / "model" / "model.safetensors").read_bytes())

    ws, wr = weights(tmp_path / "straight"), weights(run)
    assert all(torch.equal(ws[k], wr[k]) for k in ws)


def test_poses_reads_info_pose_or_names_the_env_without_one() -> None:
    """One reader of ``info['pose']`` for both trainers' waypoint seeking."""
    from daac.agents.seeker import poses

    got = poses({"pose": [[1, 2, 3], [4, 5, 6]]}, 2, "daac/ObstacleAvoidance-v0")
    assert got.dtype == np.float64 and got.shape == (2, 3) and got[1, 2] == 6.0
    with pytest.raises(DaacInputError, match=r"seek_prob: CartPole-v1 reports no info\['pose'\]"):
        poses({}, 2, "CartPole-v1")
