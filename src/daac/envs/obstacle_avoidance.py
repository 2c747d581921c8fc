"""``daac/ObstacleAvoidance-v0``: survive in clutter seeing only the lidar.

| | |
|---|---|
| Action space | ``Discrete(5)`` (Table 1) |
| Observation | ``Box(0.06, 4.0, (108,), float32)``: ranges in metres, beam 0 at -135 deg (right) to beam 107 at +135 deg (left) |
| Reward | eq. (12): R_crash = -10 on a crash, else v cos(w) dt - 0.01 |
| Termination | a crash (the robot disc touches an obstacle) |
| Truncation | 500 steps (Table 2; ``max_episode_steps=``) |
| Default scenario | ``avoid-training`` (Fig. 5), a new room every episode |
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from daac.envs import _kernel as K
from daac.envs.base import DaacEnv
from daac.envs.core import TaskCore
from daac.envs.vector import DaacVectorEnv
from daac.sim import constants as C


def scan_space(env: Any) -> gym.spaces.Box:
    """The lidar observation space of an env's scenario."""
    lidar = env.scenario.lidar
    return gym.spaces.Box(
        np.float32(lidar.range_min),
        np.float32(lidar.range_max),
        shape=(lidar.beams,),
        dtype=np.float32,
    )


class ObstacleAvoidanceEnv(DaacEnv):
    """Obstacle avoidance (section 3.2): observation the scan, reward eq. (12)."""

    mode: ClassVar[int] = K.MODE_AVOID
    default_scenario: ClassVar[str] = "avoid-training"

    def _task_defaults(self) -> dict[str, Any]:
        return {"max_episode_steps": C.AVOID_MAX_STEPS}

    def _make_space(self) -> gym.Space:
        return scan_space(self)

    def _obs(self) -> np.ndarray:
        return self.core.sim.scan[0].astype(np.float32)

    @staticmethod
    def _batch_obs(core: TaskCore) -> np.ndarray:
        return core.sim.scan.astype(np.float32)


class ObstacleAvoidanceVectorEnv(DaacVectorEnv):
    """N obstacle-avoiding robots, one kernel call per step (SAME_STEP autoreset)."""

    mode = K.MODE_AVOID
    default_scenario = "avoid-training"
    single_env = ObstacleAvoidanceEnv
