"""Gymnasium environments of the paper; importing this module registers them.

``gymnasium.make("daac/GoalReaching-v0")`` gives one robot;
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``
gives the native batched env (one kernel call steps all N; SAME_STEP autoreset).
"""

from __future__ import annotations

import gymnasium as gym

from daac.envs.goal_reaching import GoalReachingEnv, GoalReachingVectorEnv
from daac.envs.navigation import NavigationEnv, NavigationVectorEnv
from daac.envs.obstacle_avoidance import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv

ENV_IDS = ("daac/GoalReaching-v0", "daac/ObstacleAvoidance-v0", "daac/Navigation-v0")

_SPECS = {
    "daac/GoalReaching-v0": (
        "goal_reaching:GoalReachingEnv",
        "goal_reaching:GoalReachingVectorEnv",
    ),
    "daac/ObstacleAvoidance-v0": (
        "obstacle_avoidance:ObstacleAvoidanceEnv",
        "obstacle_avoidance:ObstacleAvoidanceVectorEnv",
    ),
    "daac/Navigation-v0": ("navigation:NavigationEnv", "navigation:NavigationVectorEnv"),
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
    "ENV_IDS",
    "GoalReachingEnv",
    "GoalReachingVectorEnv",
    "NavigationEnv",
    "NavigationVectorEnv",
    "ObstacleAvoidanceEnv",
    "ObstacleAvoidanceVectorEnv",
]
