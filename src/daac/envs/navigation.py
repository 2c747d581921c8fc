"""``daac/Navigation-v0``: reach a scenario's goals in order without a collision.

| | |
|---|---|
| Action space | ``Discrete(5)`` (Table 1) |
| Observation | ``Dict(scan=Box(0.06, 4.0, (108,)), goal=Box([0, -pi], [inf, pi], (2,)))`` |
| Reward | ``reward_navigation``: eq. (10) towards the current goal + R_crash on a crash |
| Termination | the last goal is reached, or a collision |
| Truncation | ``max_steps_per_goal`` of the scenario, counted afresh for each goal (no ``max_episode_steps``) |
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
    """Navigation: reach the scenario's goals in order without a collision (scan and goal).

    ## Action Space
    ``Discrete(5)``: the (v m/s, w rad/s) pairs of Table 1, each held dt = 0.2 s.

    ## Observation Space
    ``Dict(scan=Box(0.06, 4.0, (108,)), goal=Box([0, -pi], [inf, pi], (2,)))``, float32: the
    lidar ranges (m) and the current goal's distance (m) and bearing (rad); the goal entry
    switches to the next goal on the step a goal is reached.

    ## Rewards
    ``reward_navigation``: eq. (10) towards the current goal, plus ``r_crash`` (-10) on a crash.

    ## Starting State
    The start pose and goals of a listed episode (``three-goals``, Fig. 9, has one): uniform
    over the list, or ``reset(options={"episode": k})``. A generated scenario
    (``cluttered``, ``turtlebot3-world``) draws a new world, start and goal.

    ## Episode End
    Terminates when the last goal is reached, or on a collision. Truncates when a goal
    takes more than the scenario's ``max_steps_per_goal`` steps (counted afresh per goal);
    ``max_episode_steps=`` is refused (it was ignored), ``gymnasium.make(id,
    max_episode_steps=N)`` adds Gymnasium's TimeLimit.

    ## Arguments
    | argument | default | what |
    |---|---|---|
    | ``scenario`` | ``"three-goals"`` | built-in name, scenario YAML path or Scenario (docs/scenarios.md) |
    | ``noise_std`` | the scenario's (0.01 m) | lidar range noise std, metres; 0 turns it off |
    | ``lidar_range`` | the scenario's (4 m) | a shorter lidar maximum range, metres |
    | ``crash_range`` | 0 m | also end as a crash when a beam reads below this |
    | ``c_reach``, ``r_reach``, ``c_p``, ``c_t_goal``, ``r_crash`` | 0.3 m, 10, 2, 0.01, -10 | reward constants (``TaskConfig``) |
    | ``render_mode`` | None | ``"rgb_array"`` or ``"human"`` |

    ``info["goals_reached"]`` counts the goals reached so far. :class:`NavigationVectorEnv`
    (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``) takes the same
    plus ``num_envs`` and ``parallel``.

    ## Version History
    * v0: the successive-goal task of the paper's Fig. 9 evaluation.
    """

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
