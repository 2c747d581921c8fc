"""``daac/Navigation-v0``: reach a scenario's goals in order without a collision.

| | |
|---|---|
| Action space | ``Discrete(5)`` (Table 1) |
| Observation | ``Dict(scan=Box(0.06, 4.0, (108,)), goal=Box([0, -pi], [inf, pi], (2,)))`` |
| Reward | ``reward_navigation``: eq. (10) towards the current goal + R_crash on a crash |
| Termination | the last goal is reached, or a collision |
| Truncation | ``max_steps_per_goal`` of the scenario, counted afresh for each goal |
| Default scenario | ``three-goals`` (Fig. 9) |

``info["goals_reached"]`` counts goals reached so far; the observation's goal
switches to the next one on the step a goal is reached.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np

from daac.envs import _kernel as K
from daac.envs.base import DaacEnv
from daac.envs.core import TaskCore
from daac.envs.goal_reaching import GoalReachingEnv
from daac.envs.obstacle_avoidance import scan_space
from daac.envs.vector import DaacVectorEnv


class NavigationEnv(DaacEnv):
    """Navigation through successive goals: Dict observation of scan and goal."""

    mode: ClassVar[int] = K.MODE_NAV
    default_scenario: ClassVar[str] = "three-goals"

    def _make_space(self) -> gym.Space:
        return gym.spaces.Dict(
            {"scan": scan_space(self), "goal": GoalReachingEnv._make_space(self)}  # type: ignore[arg-type]
        )

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "scan": self.core.sim.scan[0].astype(np.float32),
            "goal": self.core.goal_obs[0].astype(np.float32),
        }

    @staticmethod
    def _batch_obs(core: TaskCore) -> dict[str, np.ndarray]:
        return {"scan": core.sim.scan.astype(np.float32), "goal": core.goal_obs.astype(np.float32)}


class NavigationVectorEnv(DaacVectorEnv):
    """N navigating robots, one kernel call per step (SAME_STEP autoreset)."""

    mode = K.MODE_NAV
    default_scenario = "three-goals"
    single_env = NavigationEnv
