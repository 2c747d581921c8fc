"""Global planning on map worlds: an inflated costmap, A* and a lookahead path follower.

Nav2 pairs a global planner with a local controller; here the planner feeds a
mapless controller (DAAC) one waypoint at a time. Imports ``daac.sim`` and the
numpy-only follower of ``daac.runtime.path`` (which the robot bridge shares).
"""

from daac.planning.astar import astar
from daac.planning.costmap import Costmap, CostmapCache, PlannerConfig
from daac.planning.follow import PathFollower

__all__ = ["Costmap", "CostmapCache", "PathFollower", "PlannerConfig", "astar"]
