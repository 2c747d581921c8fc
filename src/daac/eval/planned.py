"""``--planner astar``: a global planner in front of any policy, on map worlds.

As Nav2 pairs a global planner with a local controller, :class:`PlannedPolicy`
plans each goal on the episode's map (``daac.planning``: the occupancy grid
inflated by the robot radius, A*) and hands the wrapped policy (DAAC, the
local controller) the path point ``lookahead`` metres ahead instead of the
goal, replanning when the robot strays more than ``replan_distance`` from the
path or its goal changes. The waypoint is the farthest path point within
``lookahead`` whose straight line from the robot crosses no inflated cell (so
it never lies across a corner). The controller sees it at its bearing and at
the distance min(lookahead, path length left): eq. (15)'s D_g then fires only
within D_g of the goal *along the path*, and there the Goal network follows
the path round the last obstacle instead of heading straight at the goal.
On a straight last stretch this is the goal observation itself. Where no
path exists (an unreachable goal) the controller sees the goal unchanged.

The map is ``Episode.planner_world``: the world without the obstacles a
static map misses (``unmapped:``), which only the controller's scan shows.
With ``PlannerConfig.mark_scan`` each robot plans on its own copy of that
costmap for the episode, with every scan's returns marked in it
(:mod:`daac.planning.marking`, Nav2's obstacle layer), and replans when its
path crosses a cell a scan just made lethal.

With ``PlannerConfig.rotate_to_path`` / ``rotate_inside_turn`` (Nav2's rotation shim)
``last["spin_request"]`` (N,) asks for an in-place turn toward the carrot (+1 left, -1
right, 0 none); the recovery shield (``+shield-spin-stop``) runs it as the proposal, a
robot without in-place turns ignores it (docs/TRAINING.md, "Session 23").

Contract with the runner (beyond :class:`~daac.eval.policy.Policy`):
``obs["pose"]`` (N, 3) is each robot's world pose (a localised robot's
estimate; the wrapped policy never sees it), ``obs["slot"]`` (N,) the slot of
each row (default: row i is slot i), ``obs["running"]`` (N,) bool whether each
row's slot still runs an episode (default: all), and the runner announces each
new episode's world with :func:`begin_episodes`. A row whose episode has ended
(arrived, collided or timed out: the runner keeps stepping its parked robot on
its last observation) is neither planned for nor marked: its wrapped policy
sees the goal observation unchanged, and its action is ignored.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from daac.errors import DaacInputError
from daac.eval.policy import Policy
from daac.planning import Costmap, CostmapCache, PathFollower, PlannerConfig
from daac.planning.follow import poses_to_path
from daac.planning.marking import ScanMarks, check_marks_memory
from daac.runtime.inputs import episode_mask, robot_count
from daac.runtime.path import keep_rotating, turning_radius
from daac.sim import constants as C
from daac.sim.config import LidarConfig
from daac.sim.scenario import Episode, Scenario
from daac.sim.world import World

PLANNERS = ("astar",)
_GOAL_MOVED = 0.05  # metres: the goal obs now names another goal, plan again


def begin_episodes(policy: object, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
    """Tell ``policy`` which episode each of ``slots`` now runs, if it wants to know."""
    fn = getattr(policy, "begin_episodes", None)
    if fn is not None:
        fn(np.asarray(slots, dtype=np.int64), list(episodes))


def require_map(scenario: Scenario, planner: str = "astar") -> None:
    """One clear error when ``scenario`` has no map to plan on."""
    if scenario.grid is None:
        raise DaacInputError(
            f"scenario '{scenario.name}' has no map to plan on",
            field=f"--planner {planner}",
            expected="a scenario whose world has a `map:` (turtlebot3-world, bookstore,"
            " turtlebot3-tour or a YAML file with world.map)",
        )


class PlannedPolicy:
    """``inner`` driven along A* paths on the episode's map (see the module docstring)."""

    needs_map = True

    def __init__(
        self, inner: Policy, config: PlannerConfig | None = None, lidar: LidarConfig | None = None
    ) -> None:
        self.inner = inner
        self.config = config or PlannerConfig()
        self.lidar = lidar or LidarConfig()  # the layout of obs["scan"] (mark_scan)
        self.name = f"{inner.name}+planner"
        self.last: dict[str, np.ndarray] = {}
        self._maps = CostmapCache(self.config)
        self._turn_radius = turning_radius(self._actions())  # rotate_inside_turn's circles
        self.reset(0)

    @property
    def actions(self) -> Any:
        """The wrapped policy's action table (a shield in front checks these actions)."""
        return getattr(self.inner, "actions", None)

    @property
    def params(self) -> dict[str, float]:
        out = dict(getattr(self.inner, "params", {}) or {})
        out.update(
            {
                f"planner_{k}": float(v)
                for k, v in vars(self.config).items()
                if isinstance(v, int | float) and not isinstance(v, bool)
            }
        )
        return out

    def reset(self, num: int) -> None:
        num = robot_count(num)
        if num:
            self.inner.reset(num)
        self._world: list[World | None] = [None] * num
        self._follow: list[PathFollower | None] = [None] * num
        self._marks: list[ScanMarks | None] = [None] * num
        self._goal = np.full((num, 2), np.nan)
        self.replans = np.zeros(num, dtype=np.int64)
        self._replanned = np.zeros(num, dtype=bool)
        self._rotating = np.zeros(num, dtype=bool)  # asking for the in-place turn (rotate_*)
        self.last = {}

    def episode_start(self, mask: np.ndarray) -> None:
        mask = episode_mask(mask)
        fn = getattr(self.inner, "episode_start", None)
        if fn is not None:
            fn(mask)
        for i in np.flatnonzero(mask):
            self._follow[i] = None
            self._marks[i] = None
            self._goal[i] = np.nan
            self.replans[i] = 0
            self._rotating[i] = False

    def executed(self, actions: np.ndarray) -> None:
        """Passed on to the inner policy (the policy contract's ``executed``)."""
        fn = getattr(self.inner, "executed", None)
        if fn is not None:
            fn(actions)

    def begin_episodes(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        for i, ep in zip(slots.tolist(), episodes, strict=True):
            known = ep.planner_world  # the map: without the obstacles it does not show
            self._costmap(known)  # build (and check) it now, not mid-episode
            self._world[i] = known
            self._follow[i] = None
            self._marks[i] = None  # a new episode: its own marks, from the map alone
            self._goal[i] = np.nan
            self.replans[i] = 0
            self._rotating[i] = False

    def _costmap(self, world: World) -> Costmap:
        return self._maps.get(world)

    def _scan_marks(self, i: int, world: World) -> ScanMarks:
        """Slot ``i``'s marked copy of the map's costmap for this episode (mark_scan)."""
        marks = self._marks[i]
        if marks is None:
            base = self._costmap(world)
            check_marks_memory(len(self._marks), base)  # one copy a slot: before any is made
            marks = self._marks[i] = ScanMarks(base, self.lidar)
        return marks

    def _robot_costmap(self, i: int, world: World) -> Costmap:
        """Slot ``i``'s costmap: the map's, or with mark_scan its own marked copy."""
        if not self.config.mark_scan:
            return self._costmap(world)
        return self._scan_marks(i, world).costmap

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        if "pose" not in obs:
            raise ValueError(f"policy '{self.name}' needs obs['pose'] (the robots' world poses)")
        pose = np.asarray(obs["pose"], dtype=np.float64)
        goal_obs = np.array(obs["goal"], dtype=np.float32, copy=True)
        n = len(pose)
        slots = np.asarray(obs.get("slot", np.arange(n)), dtype=np.int64)
        if slots.shape != (n,) or (n and (slots.min() < 0 or slots.max() >= len(self._world))):
            raise ValueError(
                f"policy '{self.name}' was reset for {len(self._world)} robots;"
                f" got rows for slots {slots.tolist()}"
            )
        running = np.asarray(obs.get("running", np.ones(n, dtype=bool)))
        if running.shape != (n,) or running.dtype != np.bool_:
            raise ValueError(
                f"policy '{self.name}' needs obs['running'] as {n} booleans;"
                f" got {running.dtype} shape {running.shape}"
            )
        waypoint = np.full((n, 2), np.nan)
        spin = np.zeros(n)  # the in-place turn asked for: +1 left, -1 right, 0 none
        self._replanned = np.zeros(len(self._world), dtype=bool)
        cfg = self.config
        scan = np.asarray(obs["scan"]) if cfg.mark_scan else None
        for row, i in enumerate(slots.tolist()):
            world = self._world[i]
            if world is None or not running[row]:
                continue  # no episode here, or it has ended: nothing to plan or to mark
            x, y, yaw = pose[row]
            d, phi = float(obs["goal"][row, 0]), float(obs["goal"][row, 1])
            goal = np.array([x + d * math.cos(yaw + phi), y + d * math.sin(yaw + phi)])
            f = self._follow[i]
            blocked = False
            if scan is not None:
                marks = self._scan_marks(i, world)  # this episode's, made on first use
                if marks.mark(pose[row], scan[row]) and f is not None:
                    blocked = marks.crosses_fresh(f.path[f.k :])
            if blocked or f is None or not np.all(np.abs(goal - self._goal[i]) <= _GOAL_MOVED):
                f = self._plan(i, world, pose[row], goal)
            if f is None:
                continue  # no path: the controller sees the goal itself
            visible = self._robot_costmap(i, world).visible
            carrot, strayed, left = f.update(pose[row, :2], visible)
            if strayed:
                f = self._plan(i, world, pose[row], goal)
                if f is None:
                    continue
                carrot, _, left = f.update(pose[row, :2], visible)
            waypoint[row] = carrot
            a = math.atan2(carrot[1] - y, carrot[0] - x) - yaw
            a = math.atan2(math.sin(a), math.cos(a))
            told = min(cfg.lookahead, left)
            if cfg.waypoint_distance == "carrot":
                told = min(told, math.hypot(carrot[0] - x, carrot[1] - y))
            goal_obs[row] = (told, a)
            spin[row] = self._rotation(i, carrot - pose[row, :2], yaw, a)
        acts = self.inner.act({**obs, "goal": goal_obs})
        self.last = {
            **(getattr(self.inner, "last", None) or {}),
            "waypoint": waypoint,
            "replan": self._replanned[slots].copy(),
            "spin_request": spin,
        }
        return acts

    def _rotation(self, i: int, to_carrot: np.ndarray, yaw: float, bearing: float) -> float:
        """Slot ``i``'s in-place turn request (``PlannerConfig.rotate_*``,
        :func:`~daac.runtime.path.keep_rotating`): +1 left, -1 right, 0 none."""
        cfg = self.config
        c, s = math.cos(yaw), math.sin(yaw)
        self._rotating[i] = keep_rotating(
            bool(self._rotating[i]), bool(self._replanned[i]),
            c * to_carrot[0] + s * to_carrot[1], -s * to_carrot[0] + c * to_carrot[1], bearing,
            threshold=cfg.rotate_to_path, inside_turn=cfg.rotate_inside_turn,
            radius=self._turn_radius, until=cfg.rotate_until,
        )  # fmt: skip
        return math.copysign(1.0, bearing) if self._rotating[i] else 0.0

    def _plan(self, i: int, world: World, pose: np.ndarray, goal: np.ndarray) -> Any:
        cm = self._robot_costmap(i, world)
        cfg = self.config
        self._goal[i] = goal
        self.replans[i] += 1
        self._replanned[i] = True
        poses = cm.plan_poses(pose, goal, self._actions()) if cfg.kinematic else None
        if poses is not None:
            pts, turning = poses_to_path(poses)
            self._follow[i] = PathFollower(
                pts, cfg.lookahead, cfg.replan_distance, turning, cfg.turn_limit
            )
            return self._follow[i]
        path = cm.plan(pose[:2], goal)  # the grid path (or the fallback of the kinematic one)
        self._follow[i] = (
            None if path is None else PathFollower(path, cfg.lookahead, cfg.replan_distance)
        )
        return self._follow[i]

    def _actions(self) -> np.ndarray:
        acts = self.actions
        table = C.ACTIONS if acts is None else acts
        return np.asarray(table, dtype=np.float64).reshape(-1, 2)


def with_planner(
    policy: Policy,
    planner: str | None,
    config: PlannerConfig | None = None,
    lidar: LidarConfig | None = None,
) -> Policy:
    """``policy`` behind the named global planner (None: unchanged); ``lidar`` is the
    layout of the scans it sees (read only with ``config.mark_scan``)."""
    if planner is None:
        return policy
    if planner not in PLANNERS:
        from daac.errors import unknown_choice

        raise unknown_choice("planner", planner, PLANNERS, field="--planner")
    return PlannedPolicy(policy, config, lidar)
