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
    """Obstacle avoidance (section 3.2): survive in clutter seeing only the lidar.

    ## Action Space
    ``Discrete(5)``: the (v m/s, w rad/s) pairs of Table 1, each held dt = 0.2 s.

    ## Observation Space
    ``Box(0.06, 4.0, (108,), float32)``: lidar ranges in metres, beam 0 at -135 deg (right)
    to beam 107 at +135 deg (left); the bounds follow the scenario's lidar.

    ## Rewards
    Eq. (12): ``r_crash`` (-10) on a crash, else v cos(w) dt - ``c_t_avoid`` (0.01).

    ## Starting State
    In ``avoid-training`` (Fig. 5) a new 7 x 7 m room is drawn every episode (4 boxes and
    6 discs kept off the walls and the spawn point) and the robot starts at the origin
    with a uniform random heading. A file scenario starts a listed episode: uniform over
    the list, or ``reset(options={"episode": k})``.

    ## Episode End
    Terminates on a crash: the robot disc touching an obstacle, or a beam reading below
    ``crash_range``. Truncates after ``max_episode_steps`` (Table 2: 500).

    ## Arguments
    | argument | default | what |
    |---|---|---|
    | ``scenario`` | ``"avoid-training"`` | built-in name, scenario YAML path or Scenario (docs/scenarios.md) |
    | ``noise_std`` | the scenario's (0.01 m) | lidar range noise std, metres; 0 turns it off |
    | ``lidar_range`` | the scenario's (4 m) | a shorter lidar maximum range, metres (eq. (18)'s d_l) |
    | ``crash_range`` | 0 m | also end as a crash when a beam reads below this (``fast_avoid``: c_danger, 0.5 m) |
    | ``max_episode_steps`` | 500 | step cap (Table 2) |
    | ``r_crash``, ``c_t_avoid``, ``c_danger`` | -10, 0.01, 0.5 m | eq. (12) constants; ``info["danger"]`` is min range < c_danger |
    | ``render_mode`` | None | ``"rgb_array"`` or ``"human"`` |

    :class:`ObstacleAvoidanceVectorEnv` (``gymnasium.make_vec(..., vectorization_mode=
    "vector_entry_point")``) takes the same plus ``num_envs`` and ``parallel``.

    ## Version History
    * v0: the task of the paper (section 3.2, Fig. 5, Table 2).
    """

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
