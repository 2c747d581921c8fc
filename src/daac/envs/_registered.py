"""Entry points of the registered single envs: ``gymnasium.make`` caps their episodes.

``gymnasium.make(id)`` wraps the env in ``TimeLimit(spec.max_episode_steps)``
(Table 2: 250 goal / 500 avoid steps) and ``gymnasium.make(id,
max_episode_steps=N)`` in ``TimeLimit(N)``; the TimeLimit wrapper is then the
cap, so the env's own cap is lifted unless the caller sets one (``self.task`` still
states the task's cap, Table 2, for model.json). Built directly
(``GoalReachingEnv()``), an env keeps its own cap (``max_episode_steps=``).
``info["is_success"]`` is valid at either kind of truncation.
"""

from __future__ import annotations

from typing import Any

from daac.envs.goal_reaching import GoalReachingEnv
from daac.envs.obstacle_avoidance import ObstacleAvoidanceEnv


def goal_reaching(**kwargs: Any) -> GoalReachingEnv:
    """``daac/GoalReaching-v0`` under gymnasium's TimeLimit."""
    return GoalReachingEnv(**kwargs, time_limit_wrapper="max_episode_steps" not in kwargs)


def obstacle_avoidance(**kwargs: Any) -> ObstacleAvoidanceEnv:
    """``daac/ObstacleAvoidance-v0`` under gymnasium's TimeLimit."""
    return ObstacleAvoidanceEnv(**kwargs, time_limit_wrapper="max_episode_steps" not in kwargs)
