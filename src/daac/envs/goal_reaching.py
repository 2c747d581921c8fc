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
    """Goal reaching (section 3.1): drive to a goal given only its distance and bearing.

    ## Action Space
    ``Discrete(5)``: the (v m/s, w rad/s) pairs of Table 1, each held dt = 0.2 s.

    ## Observation Space
    ``Box([0, -pi], [inf, pi], (2,), float32)``: the goal's distance d_g (m) and bearing
    phi_g (rad, counter-clockwise from the heading) in the robot frame.

    ## Rewards
    Eq. (10): ``r_reach`` (10) on the step that ends within ``c_reach`` (0.3 m) of the goal,
    else ``c_p`` (2) times the distance gained towards it minus ``c_t_goal`` (0.01).

    ## Starting State
    In ``goal-training`` (Fig. 4) the robot starts at the origin facing +x and the goal is
    uniform in the 10 x 10 m square around it, drawn again if closer than 0.5 m. A file
    scenario starts a listed episode: uniform over the list, or
    ``reset(options={"episode": k})``.

    ## Episode End
    Terminates when the goal is reached, or on a collision in a world with obstacles.
    Truncates after ``max_episode_steps`` (Table 2: 250).

    ## Arguments
    | argument | default | what |
    |---|---|---|
    | ``scenario`` | ``"goal-training"`` | built-in name, scenario YAML path or Scenario (docs/scenarios.md) |
    | ``max_episode_steps`` | 250 | step cap (Table 2) |
    | ``c_reach``, ``r_reach``, ``c_p``, ``c_t_goal`` | 0.3 m, 10, 2, 0.01 | the eq. (10) constants (``TaskConfig``) |
    | ``crash_range`` | 0 m | also end as a crash when a beam reads below this; 0: only the disc touching |
    | ``noise_std``, ``lidar_range`` | the scenario's | lidar noise std and range (m): only ``info["min_range"]`` sees them here |
    | ``render_mode`` | None | ``"rgb_array"`` or ``"human"`` |

    :class:`GoalReachingVectorEnv` (``gymnasium.make_vec(..., vectorization_mode=
    "vector_entry_point")``) takes the same plus ``num_envs`` and ``parallel``.

    ## Version History
    * v0: the task of the paper (section 3.1, Fig. 4, Table 2).
    """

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
