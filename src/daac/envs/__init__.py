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

GOAL_ENV_ID = "daac/GoalReaching-v0"
AVOID_ENV_ID = "daac/ObstacleAvoidance-v0"
NAV_ENV_ID = "daac/Navigation-v0"
ENV_IDS = (GOAL_ENV_ID, AVOID_ENV_ID, NAV_ENV_ID)

_SPECS = {
    GOAL_ENV_ID: ("goal_reaching:GoalReachingEnv", "goal_reaching:GoalReachingVectorEnv"),
    AVOID_ENV_ID: (
        "obstacle_avoidance:ObstacleAvoidanceEnv",
        "obstacle_avoidance:ObstacleAvoidanceVectorEnv",
    ),
    NAV_ENV_ID: ("navigation:NavigationEnv", "navigation:NavigationVectorEnv"),
}

for _id, (_single, _vector) in _SPECS.items():
    if _id not in gym.registry:
        # Episode caps live in the env itself (Table 2), so no TimeLimit wrapper.
        gym.register(
            _id,
            entry_point=f"daac.envs.{_single}",
            vector_entry_point=f"daac.envs.{_vector}",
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
