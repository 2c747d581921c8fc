"""A planning costmap of a map world: lethal cells inflated by the robot radius, and a
Nav2-style decaying cost beside them so paths keep off the walls when they can."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from daac.errors import DaacInputError, unknown_choice
from daac.planning.astar import astar
from daac.planning.lattice import cost_to_go, hybrid_astar
from daac.runtime.path import LOOKAHEAD, REPLAN_DISTANCE, ROTATE_TO_PATH
from daac.sim import constants as C
from daac.sim.action_sets import SPIN_RATE
from daac.sim.kernels import clearance_batch
from daac.sim.world import World

WAYPOINT_DISTANCES = ("path", "carrot")
ROTATE_UNTIL: float = SPIN_RATE * C.DT
"""Radians: one decision of the spin-stop set's in-place turn (the rotation request ends
within it; a further turn would overshoot by as much as it corrects)."""
CLEARANCE_REACH = 3.0
"""Clearance is computed up to this far (metres); the cost beside walls is flat beyond it."""


@dataclass(frozen=True)
class PlannerConfig:
    """The global planner and path follower (``--planner astar``; docs/design.md).

    Attributes:
        robot_radius: the disc the map is inflated by, metres (Turtlebot2: 0.177).
        inflation: lethal margin beyond the radius, metres: cells whose centre
            is within ``robot_radius + inflation`` of an obstacle are never planned through.
        cost_weight: extra per-metre cost right at the lethal boundary
            (Nav2's inflation layer: 1 + weight * exp(-scaling * (d - r))).
        cost_scaling: decay of that extra cost with distance, 1/m.
        lookahead: the waypoint handed to the controller lies this far ahead
            along the path, metres (a pure-pursuit carrot).
        replan_distance: replan when the robot is farther than this from the
            path, metres.
        resolution: planning cell size, metres; None = the map's.
        goal_tolerance: a goal inside the inflation is planned to the nearest
            free cell within this distance, metres (c_reach: reaching it counts).
        kinematic: plan with the robot's own actions and heading (hybrid A*,
            :mod:`daac.planning.lattice`) instead of on the grid alone; the grid
            path is the fallback when that search finds nothing.
        turn_limit: on a kinematic path, the carrot lies at most this much
            driven turning (radians) ahead of the robot's projection.
        waypoint_distance: the distance the controller is told: ``"path"``,
            min(lookahead, path length left), so eq. (15)'s D_g fires only near
            the real goal; or ``"carrot"``, the straight distance to the carrot,
            so D_g also fires where the carrot is drawn in (a corner cuts the
            line of sight, a sharp turn) and the Goal network steers round it.
        rotate_to_path: Nav2's rotation shim, as a request: where a new path (a plan or
            a replan) starts with its carrot more than this many radians off the heading,
            the planner asks for an in-place turn toward the carrot until it bears within
            ``rotate_until``; within [0, pi], 0 = never. Default pi / 4 (Nav2's; session
            23's rule). Only a robot with in-place turns runs it: behind the recovery
            shield (``+shield-spin-stop``) the shield checks the turn as the policy's
            proposal; elsewhere the request is ignored.
        rotate_inside_turn: ask for that turn also while the carrot (near the goal: the
            goal) lies inside a circle of the policy's sharpest forward turn
            (:func:`~daac.runtime.path.inside_turning_circle`), which the policy's
            forward arcs can only circle. Default true (session 23's rule 2).
        rotate_until: the turn ends when the carrot bears within this, radians (default:
            one decision of the spin-stop set's in-place turn, SPIN_RATE * DT).
        mark_scan: an obstacle layer (off by default): each robot plans on its
            own copy of the costmap for the episode, in which every scan's
            returns (short of the lidar's range_max) are marked as obstacles,
            inflated as the map's are (lethal within ``robot_radius +
            inflation``), so obstacles the map lacks enter its plans; it replans
            when its path crosses a cell a scan just made lethal. Marks are never
            cleared (the clutter is static). :mod:`daac.planning.marking`.
    """

    robot_radius: float = C.ROBOT_RADIUS
    inflation: float = 0.15  # benchmarks/ablate_planner.py on validation episodes
    cost_weight: float = 4.0
    cost_scaling: float = 3.0
    lookahead: float = LOOKAHEAD  # 2 m: benchmarks/ablate_planner.py on validation episodes
    replan_distance: float = REPLAN_DISTANCE  # 0.5 m (the robot bridge's path follower shares both)
    resolution: float | None = None
    goal_tolerance: float = C.C_REACH
    kinematic: bool = False
    turn_limit: float = math.pi / 2  # a point past a quarter turn lies beside or behind
    waypoint_distance: str = "path"
    mark_scan: bool = False
    rotate_to_path: float = ROTATE_TO_PATH  # pi / 4: session 23's rule (docs/TRAINING.md)
    rotate_inside_turn: bool = True  # session 23's rule 2 (docs/TRAINING.md)
    rotate_until: float = ROTATE_UNTIL

    def __post_init__(self) -> None:
        positive = ("robot_radius", "lookahead", "replan_distance", "resolution", "rotate_until")
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name == "resolution":
                continue
            if f.name == "waypoint_distance":
                if v not in WAYPOINT_DISTANCES:
                    raise unknown_choice("waypoint distance", v, WAYPOINT_DISTANCES,
                                         field="planner.waypoint_distance")  # fmt: skip
                continue
            if f.name in ("kinematic", "mark_scan", "rotate_inside_turn"):
                if not isinstance(v, bool):
                    raise DaacInputError(
                        f"{v!r}", field=f"planner.{f.name}", expected="true or false"
                    )
                continue
            if f.name == "rotate_to_path" and not (_number(v) and 0.0 <= v <= math.pi):
                raise DaacInputError(
                    f"{v!r}", field="planner.rotate_to_path", expected="radians in [0, pi]"
                )
            strict = f.name in positive
            if not (_number(v) and (v > 0 if strict else v >= 0)):
                raise DaacInputError(
                    f"{v!r}",
                    field=f"planner.{f.name}",
                    expected="a finite number " + ("> 0" if strict else ">= 0"),
                )

    @property
    def lethal_distance(self) -> float:
        """Cells whose centre is at most this far from an obstacle are lethal, metres."""
        return self.robot_radius + self.inflation


def _number(v: object) -> bool:
    """A finite int or float (a bool is neither)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


#: Most cells of a costmap: building one takes ~100 bytes a cell, so the cap keeps it
#: under ~3.4 GB (and ~20 s); an obstacle far off the map would widen it without bound.
MAX_COSTMAP_CELLS = 2**25


def lattice_shape(extent: tuple[float, float, float, float], resolution: float) -> tuple[int, int]:
    """(W, H) cells of ``resolution`` covering ``extent``; one error over MAX_COSTMAP_CELLS."""
    x0, y0, x1, y1 = extent
    w = max(1, math.ceil((x1 - x0) / resolution))
    h = max(1, math.ceil((y1 - y0) / resolution))
    if w * h > MAX_COSTMAP_CELLS:
        box = ", ".join(f"{v:g}" for v in extent)
        raise DaacInputError(
            f"the world spans [{box}] m: {w} x {h} cells of {resolution:g} m, too many to plan on",
            field="planner",
            expected=f"at most {MAX_COSTMAP_CELLS} cells (obstacles near the map: one far off"
            " it widens the planner's grid to reach it)",
        )
    return w, h


class Costmap:
    """Per-metre traversal costs on a world-frame lattice over a map world.

    Attributes:
        origin: (x, y) of the lower-left corner of cell [0, 0].
        resolution: cell edge, metres.
        clearance: (H, W) distance from each cell centre to the nearest obstacle.
        cost: (H, W) per-metre cost, ``inf`` on lethal cells.
    """

    def __init__(self, world: World, config: PlannerConfig | None = None) -> None:
        if world.grid is None:
            raise DaacInputError(
                "the world has no map to plan on",
                field="planner",
                expected="a scenario whose world has a `map:` (e.g. turtlebot3-world, bookstore)",
            )
        self.config = cfg = config or PlannerConfig()
        self.resolution = res = float(cfg.resolution or world.grid.resolution)
        x0, y0, x1, y1 = world.extent()
        w, h = lattice_shape((x0, y0, x1, y1), res)
        self.origin = (float(x0), float(y0))
        jj, ii = np.meshgrid(np.arange(w), np.arange(h))
        pts = np.column_stack([x0 + (jj.ravel() + 0.5) * res, y0 + (ii.ravel() + 0.5) * res])
        d = clearance_batch(pts, world, CLEARANCE_REACH)
        d[world.inside_obstacle(pts)] = 0.0
        self.clearance = d.reshape(h, w)
        r = cfg.lethal_distance
        extra = cfg.cost_weight * np.exp(-cfg.cost_scaling * (self.clearance - r))
        self.cost = np.where(self.clearance <= r, np.inf, 1.0 + extra)
        self._to_go: dict[tuple[int, int], np.ndarray] = {}
        # The kinematic planner's cost: only a cell the robot disc may touch is lethal
        # (clearance within the radius plus half a cell diagonal, the sampling error);
        # the inflation band keeps the decaying cost, continued, so a turn may cross it.
        hard = cfg.robot_radius + res * math.sqrt(0.5)
        self.kinematic_cost = np.where(self.clearance <= hard, np.inf, 1.0 + extra)

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self.cost.shape
        return (h, w)

    def cell(self, xy: np.ndarray) -> tuple[int, int]:
        """The (row, column) of the cell holding world point ``xy``, clipped to the lattice."""
        h, w = self.shape
        j = int(np.clip(math.floor((xy[0] - self.origin[0]) / self.resolution), 0, w - 1))
        i = int(np.clip(math.floor((xy[1] - self.origin[1]) / self.resolution), 0, h - 1))
        return (i, j)

    def centres(self, cells: np.ndarray) -> np.ndarray:
        """World-frame centres (M, 2) of cells (M, 2) rows (i, j)."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        return np.column_stack(
            [
                self.origin[0] + (c[:, 1] + 0.5) * self.resolution,
                self.origin[1] + (c[:, 0] + 0.5) * self.resolution,
            ]
        )

    def lethal_at(self, xy: np.ndarray) -> np.ndarray:
        """True (M,) where world points (M, 2) fall in lethal cells."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.array([not math.isfinite(self.cost[self.cell(p)]) for p in pts], dtype=bool)

    def visible(self, a: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """True (M,) where the straight segment from ``a`` (x, y) to each of ``targets``
        (M, 2) crosses no lethal cell (sampled every half cell).

        From inside the inflation, where every line crosses lethal cells, a cell
        blocks only if it is more than a cell's size closer to an obstacle than
        ``a`` itself (and ``a``'s own cell never does): the robot sees along the
        wall it is beside and the way out, not only the nearest path point.
        """
        t = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
        a = np.asarray(a, dtype=np.float64)[:2]
        if len(t) == 0:
            return np.zeros(0, dtype=bool)
        length = float(np.hypot(*(t - a).T).max())
        k = max(2, int(math.ceil(2 * length / self.resolution)) + 1)
        f = np.linspace(0.0, 1.0, k)[None, :, None]
        pts = a + f * (t - a)[:, None, :]  # (M, k, 2)
        h, w = self.shape
        j = np.clip(np.floor((pts[..., 0] - self.origin[0]) / self.resolution), 0, w - 1)
        i = np.clip(np.floor((pts[..., 1] - self.origin[1]) / self.resolution), 0, h - 1)
        own = float(self.clearance[self.cell(a)])
        limit = min(self.config.lethal_distance, own - self.resolution)
        lethal = self.clearance[i.astype(np.intp), j.astype(np.intp)] <= limit
        lethal &= ~((i == i[:, :1]) & (j == j[:, :1]))  # the start cell does not count
        return np.asarray(~lethal.any(axis=1), dtype=bool)

    def _free_goal(self, goal: tuple[int, int]) -> tuple[int, int] | None:
        """The goal cell, or the nearest non-lethal cell within the goal tolerance."""
        if math.isfinite(self.cost[goal]):
            return goal
        k = int(math.ceil(self.config.goal_tolerance / self.resolution))
        i0, j0 = goal
        h, w = self.shape
        best, best_d = None, math.inf
        for i in range(max(0, i0 - k), min(h, i0 + k + 1)):
            for j in range(max(0, j0 - k), min(w, j0 + k + 1)):
                dd = math.hypot(i - i0, j - j0) * self.resolution
                ok = math.isfinite(self.cost[i, j]) and dd <= self.config.goal_tolerance
                if ok and dd < best_d:
                    best, best_d = (i, j), dd
        return best

    def plan(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A world-frame path (M, 2) from ``start`` (x, y) to ``goal`` (x, y), or None.

        The path runs through cell centres; its first point is the start and its
        last the goal itself. None when no path avoids the lethal cells.
        """
        s = self.cell(np.asarray(start, dtype=np.float64))
        g = self._free_goal(self.cell(np.asarray(goal, dtype=np.float64)))
        if g is None:
            return None
        cells = astar(self.cost, s, g, self.resolution, self.clearance, self.config.robot_radius)
        if len(cells) == 0:
            return None
        pts = self.centres(cells)
        return np.vstack([np.asarray(start[:2], float), pts[1:-1], np.asarray(goal[:2], float)])

    def plan_poses(self, start: np.ndarray, goal: np.ndarray, actions: np.ndarray) -> Any:
        """A kinematic path of poses (M, 3) from ``start`` (x, y, theta) that the robot
        can drive with ``actions`` (hybrid A*), ending at the goal; None if none was found."""
        g = np.asarray(goal, dtype=np.float64)[:2]
        gc = self.cell(g)
        h2 = self._to_go.get(gc)
        if h2 is None:
            h2 = cost_to_go(
                self.kinematic_cost, self.clearance, gc[0], gc[1], self.resolution,
                self.config.robot_radius,
            )  # fmt: skip
            if len(self._to_go) >= 8:
                self._to_go.pop(next(iter(self._to_go)))
            self._to_go[gc] = h2
        poses = hybrid_astar(
            self.kinematic_cost, self.clearance, self.origin, self.resolution,
            np.asarray(start, dtype=np.float64), g, actions,
            radius=self.config.robot_radius, tolerance=self.config.goal_tolerance, heuristic=h2,
        )  # fmt: skip
        if poses is None:
            return None
        last = np.array([[g[0], g[1], poses[-1, 2]]])
        return np.vstack([poses, last])


class CostmapCache:
    """Costmaps of ``config``, built once per world (by identity) and the last ``size``
    kept: a map suite's episodes share one world, an unmapped suite's each have their own."""

    def __init__(self, config: PlannerConfig, size: int = 8) -> None:
        self.config = config
        self.size = size
        self._maps: dict[int, tuple[World, Costmap]] = {}

    def get(self, world: World) -> Costmap:
        """The costmap of ``world``, built on first use."""
        hit = self._maps.get(id(world))
        if hit is not None and hit[0] is world:
            return hit[1]
        cm = Costmap(world, self.config)
        if len(self._maps) >= self.size:
            self._maps.pop(next(iter(self._maps)))
        self._maps[id(world)] = (world, cm)
        return cm

    def worlds(self) -> list[World]:
        """The worlds whose costmaps are kept, oldest first."""
        return [w for w, _ in self._maps.values()]
