"""benchmarks/shield_crashes.py: its replayed shield is the recorded one (recovery actions
too), and its rear-beam lidar is one evenly spaced fan holding the robot's own beams."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import _policies
from _scripts import load_script
from daac.errors import DaacInputError
from daac.eval.runner import frozen_episodes, run_episodes
from daac.safety import Shield, ShieldConfig
from daac.safety.policy import ShieldedPolicy
from daac.sim.config import LidarConfig
from daac.sim.kernels.queries import scan_world

MOD = load_script("shield_crashes")


def test_the_rear_fan_is_evenly_spaced_and_holds_the_robots_beams() -> None:
    lidar = LidarConfig()
    ang = MOD.rear_angles(lidar)
    step = lidar.fov / (lidar.beams - 1)
    np.testing.assert_allclose(np.diff(ang), step, rtol=1e-9)
    assert -math.pi < ang[0] and ang[-1] < math.pi and ang[0] - step < -math.pi
    i = int(np.argmin(np.abs(ang - lidar.angles[0])))
    np.testing.assert_allclose(ang[i : i + lidar.beams], lidar.angles, atol=1e-12)
    world = frozen_episodes("cluttered", 1, 0).episodes[0].world
    pose = np.array([[0.0, 0.0, 0.0]])
    scan = scan_world(world, pose, ang, lidar.range_max)  # the ray kernels take the fan (they
    assert scan.shape == (1, len(ang))  # refused the old one: not evenly spaced)
    sh = MOD.with_rear(MOD.robot_for(None), lidar, ShieldConfig())
    assert sh.decide(np.full((1, len(ang)), 3.0), np.zeros(1, np.int64)).allowed[0, 0]


def test_the_replayed_shield_knows_the_recovery_actions(tmp_path: Path) -> None:
    """A straight-ahead robot facing a wall behind a shield that may stop and turn in place:
    it runs actions past Table 1, and the script's spin-stop shield allows every action the
    recorded shield ran at tier 1 on the recorded scan."""
    p = tmp_path / "wall.yaml"
    p.write_text(
        "name: wall\nworld:\n  bounds: [0.0, -2.5, 6.0, 2.5]\n  obstacles:\n"
        "    - wall: {from: [2.5, -2.5], to: [2.5, 2.5], thickness: 0.1}\n"
        "episodes:\n  - start: [0.6, 0.0, 0.0]\n    goals: [[5.0, 2.0]]\n"
        "max_steps_per_goal: 60\nlidar: {noise_std: 0.0}\n"
    )
    robot = MOD.robot_for("spin-stop")
    policy = ShieldedPolicy(_policies.Straight(), robot=robot)
    (r,) = run_episodes(p, policy, episodes=1, record=True)
    tr = r.trace
    tiers = np.asarray(tr.policy_data["shield_tier"])
    assert tr.outcome != "collision" and (np.asarray(tr.action) >= 5).any()
    shield = Shield(robot, LidarConfig(noise_std=0.0), ShieldConfig())
    for t in np.flatnonzero(tiers == 1):
        a = int(tr.action[t])
        d = shield.decide(tr.scan[t][None].astype(np.float64), np.array([a]))
        assert d.allowed[0, a], t
    assert len(MOD.robot_for(None).actions) == 5 < len(robot.actions)
    with pytest.raises(DaacInputError, match="did you mean 'spin-stop'"):
        MOD.robot_for("spin-sto")
