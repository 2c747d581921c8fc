"""``daac/GoalReaching-v0``: drive to a goal given only its distance and bearing.

| | |
|---|---|
| Action space | ``Discrete(5)``: Table 1, (v, w) = (0.4, 0), (0.2, 0.2), (0.2, -0.2), (0.1, 0.3), (0.1, -0.3) |
| Observation | ``Box([0, -pi], [inf, pi], (2,), float32)``: (d_g m, phi_g rad), goal in the robot frame |
| Reward | eq. (10): R_reach = 10 within c_reach = 0.3 m, else 2 * progress - 0.01 |
| Termination | the goal is reached (or, in a world with obstacles, a collision) |
| Truncation | 250 steps (Table 2; ``max_episode_steps=``) |
| Default scenario | ``goal-training`` (Fig. 4) |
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


class GoalReachingEnv(DaacEnv):
    """Goal reaching (section 3.1): observation (d_g, phi_g), reward eq. (10)."""

    mode: ClassVar[int] = K.MODE_GOAL
    default_scenario: ClassVar[str] = "goal-training"

    def _task_defaults(self) -> dict[str, Any]:
        return {"max_episode_steps": C.GOAL_MAX_STEPS}

    def _make_space(self) -> gym.Space:
        return gym.spaces.Box(
            np.array([0.0, -np.pi], np.float32),
            np.array([np.inf, np.pi], np.float32),
            dtype=np.float32,
        )

    def _obs(self) -> np.ndarray:
        return self.core.goal_obs[0].astype(np.float32)

    @staticmethod
    def _batch_obs(core: TaskCore) -> np.ndarray:
        return core.goal_obs.astype(np.float32)


class GoalReachingVectorEnv(DaacVectorEnv):
    """N goal-reaching robots, one kernel call per step (SAME_STEP autoreset)."""

    mode = K.MODE_GOAL
    default_scenario = "goal-training"
    single_env = GoalReachingEnv
