"""Gymnasium environments of the paper; importing this module registers them.

``gymnasium.make(GOAL_ENV_ID)`` (``"daac/GoalReaching-v0"``) gives one robot;
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``
gives the native batched env (one kernel call steps all N; SAME_STEP autoreset).
"""

from __future__ import annotations

import gymnasium as gym

from daac.envs.goal_reaching import GoalReachingEnv, GoalReachingVectorEnv
from daac.envs.navigation import NavigationEnv, NavigationVectorEnv
from daac.envs.obstacle_avoidance import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv
from daac.sim import constants as C

GOAL_ENV_ID = "daac/GoalReaching-v0"
AVOID_ENV_ID = "daac/ObstacleAvoidance-v0"
NAV_ENV_ID = "daac/Navigation-v0"
ENV_IDS = (GOAL_ENV_ID, AVOID_ENV_ID, NAV_ENV_ID)

# id: (single entry point, vector entry point, spec.max_episode_steps). The Navigation
# task caps each goal at the scenario's max_steps_per_goal, so it has no one cap.
_SPECS = {
    GOAL_ENV_ID: (
        "_registered:goal_reaching",
        "goal_reaching:GoalReachingVectorEnv",
        C.GOAL_MAX_STEPS,
    ),
    AVOID_ENV_ID: (
        "_registered:obstacle_avoidance",
        "obstacle_avoidance:ObstacleAvoidanceVectorEnv",
        C.AVOID_MAX_STEPS,
    ),
    NAV_ENV_ID: ("navigation:NavigationEnv", "navigation:NavigationVectorEnv", None),
}

for _id, (_single, _vector, _cap) in _SPECS.items():
    if _id not in gym.registry:
        gym.register(
            _id,
            entry_point=f"daac.envs.{_single}",
            vector_entry_point=f"daac.envs.{_vector}",
            max_episode_steps=_cap,
            disable_env_checker=False,
        )

__all__ = [
    "AVOID_ENV_ID",
    "ENV_IDS",
    "GOAL_ENV_ID",
    "NAV_ENV_ID",
    "GoalReachingEnv",
    "GoalReachingVectorEnv",
    "NavigationEnv",
    "NavigationVectorEnv",
    "ObstacleAvoidanceEnv",
    "ObstacleAvoidanceVectorEnv",
]
