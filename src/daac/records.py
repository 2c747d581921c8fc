"""What one episode leaves behind: its result and its recording (plain data, no simulation).

:class:`EpisodeResult` says how an episode went; :class:`Trace` holds its time
series (poses, actions, scans, the policy's explanations such as ``lam`` and
``v_o``) and the geometry of its world (:class:`WorldGeometry`). The runner
(``daac.eval.runner``) makes them, ``daac.eval.trace`` saves and loads them,
and ``daac.viz`` draws them; this module sits below all three so that none
of them imports another to get the types.

Time indexing of a Trace: ``pose``, ``scan``, ``goal``, ``goal_index`` and
``clearance`` have T + 1 rows (before the first decision, then after each
step); ``action``, ``reward`` and every policy array have T rows (decision t
is taken at ``pose[t]`` and leads to ``pose[t + 1]``).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from daac.sim import constants as C
from daac.sim.world import Circle, Obstacle, Polygon, World

CORE_ARRAYS = ("pose", "action", "scan", "goal", "goal_index", "reward", "clearance")


@dataclass
class WorldGeometry:
    """A world as plain arrays (what a trace stores).

    Attributes:
        segments: every edge the lidar sees, (S, 4) rows x0, y0, x1, y1 (metres).
        circles: discs, (C, 3) rows cx, cy, r.
        polygons: the filled shapes (boxes, walls, polygons) as vertex arrays (K_i, 2).
        bounds: (xmin, ymin, xmax, ymax) of the enclosing wall, or None.
        map_source: path of the ROS map YAML the world's occupancy grid came from.
        unmapped: (discs, polygons): how many of the last ``circles`` rows and the
            last ``polygons`` are obstacles the planner's map did not show
            (``Episode.known_world``); (0, 0) when none are, or for a trace
            recorded before it was kept.
    """

    segments: np.ndarray
    circles: np.ndarray
    polygons: list[np.ndarray] = field(default_factory=list)
    bounds: tuple[float, float, float, float] | None = None
    map_source: str | None = None
    unmapped: tuple[int, int] = (0, 0)

    @classmethod
    def from_world(cls, world: World, known: World | None = None) -> WorldGeometry:
        """The geometry of ``world`` (its grid is kept by source path only). ``known``,
        the planner's map (``Episode.known_world``), holds the first of its obstacles;
        the rest, which come last, are counted in ``unmapped``."""
        polys = [
            np.asarray(o.vertices(), dtype=np.float64)
            for o in world.obstacles
            if not isinstance(o, Circle)
        ]
        extra: tuple[Obstacle, ...] = ()
        if known is not None:  # the planner's map must be the world's first obstacles
            head = world.obstacles[: len(known.obstacles)]
            if head == known.obstacles:  # else mark nothing rather than the wrong ones
                extra = world.obstacles[len(known.obstacles) :]
        n_disc = sum(isinstance(o, Circle) for o in extra)
        src = None
        if world.grid is not None and world.grid.source:
            src = str(Path(world.grid.source).resolve())
        bounds = None if world.bounds is None else tuple(float(v) for v in world.bounds)
        return cls(
            segments=np.array(world.segments, dtype=np.float64).reshape(-1, 4),
            circles=np.array(world.circles, dtype=np.float64).reshape(-1, 3),
            polygons=polys,
            bounds=bounds,  # type: ignore[arg-type]
            map_source=src,
            unmapped=(n_disc, len(extra) - n_disc),
        )

    def unmapped_obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles the planner's map did not show (see ``unmapped``)."""
        n_disc, n_poly = self.unmapped
        discs = self.circles[len(self.circles) - n_disc :] if n_disc else self.circles[:0]
        polys = self.polygons[len(self.polygons) - n_poly :] if n_poly else []
        out: list[Obstacle] = [Circle((float(x), float(y)), float(r)) for x, y, r in discs]
        return (*out, *(Polygon(tuple(map(tuple, p.tolist()))) for p in polys))

    def to_world(self) -> World:
        """Rebuild a drawable World: shapes and bounds, and the occupancy map from its file.

        A map file that cannot be read any more is skipped with a warning (the
        shapes are still drawn). Worlds that only had bare edges come back as
        thin segments (``World.from_arrays``).
        """
        grid = None
        if self.map_source:
            from daac.sim.occupancy import load_ros_map

            try:
                grid = load_ros_map(self.map_source)
            except (OSError, ValueError) as e:
                warnings.warn(f"map {self.map_source} not drawn: {e}", stacklevel=2)
        obstacles: list[Obstacle] = [
            Circle((float(x), float(y)), float(r)) for x, y, r in self.circles
        ]
        obstacles += [Polygon(tuple(map(tuple, p.tolist()))) for p in self.polygons]
        world = World(obstacles=tuple(obstacles), bounds=self.bounds, grid=grid)
        if world.segments.shape == self.segments.shape and np.allclose(
            world.segments, self.segments
        ):
            return world
        return World.from_arrays(self.segments, self.circles, grid)


@dataclass
class Trace:
    """One recorded episode (see the module docstring for the time indexing).

    Attributes:
        pose: (T + 1, 3) x, y (m), yaw (rad).
        action: (T,) action indices.
        scan: (T + 1, beams) float32 lidar ranges the policy saw (m).
        goal: (T + 1, 2) float32 goal observation the policy saw: distance (m) and
            bearing (rad) of the current goal.
        goal_index: (T + 1,) goals reached so far (the current goal's index).
        reward: (T,) navigation reward of each step.
        clearance: (T + 1,) gap between the robot disc and the nearest obstacle (m,
            capped at 1 m by the simulator; <= 0 is a collision).
        goals: (K, 2) goal positions in order.
        world: the world's geometry.
        policy_data: every array the policy left in ``policy.last``, T rows each.
        policy_params: the policy's constants (``policy.params``, e.g. DAAC's k_d, c_t).
        dt: decision period (s); radius: robot radius (m); angles: beam angles (rad);
        range_max: lidar range (m); c_reach: goal-reached distance (m).
        scenario, policy, outcome, index: which episode this is and how it ended.
    """

    pose: np.ndarray
    action: np.ndarray
    scan: np.ndarray
    goal: np.ndarray
    goal_index: np.ndarray
    reward: np.ndarray
    clearance: np.ndarray
    goals: np.ndarray
    world: WorldGeometry
    policy_data: dict[str, np.ndarray] = field(default_factory=dict)
    policy_params: dict[str, float] = field(default_factory=dict)
    dt: float = C.DT
    radius: float = C.ROBOT_RADIUS
    angles: np.ndarray = field(
        default_factory=lambda: np.linspace(-C.LIDAR_FOV / 2, C.LIDAR_FOV / 2, C.LIDAR_BEAMS)
    )
    range_max: float = C.LIDAR_RANGE_MAX
    c_reach: float = C.C_REACH
    scenario: str = ""
    policy: str = ""
    outcome: str = ""
    index: int = 0

    @property
    def steps(self) -> int:
        """Number of decisions T."""
        return int(len(self.action))

    @property
    def time(self) -> np.ndarray:
        """Time of each pose row, seconds (T + 1,)."""
        return np.arange(len(self.pose)) * self.dt

    @property
    def reach_steps(self) -> np.ndarray:
        """Pose rows at which a goal was reached (the goal index went up)."""
        return np.flatnonzero(np.diff(self.goal_index) > 0) + 1

    def __getitem__(self, key: str) -> np.ndarray:
        """A core array (``pose``, ``action``, ...) or a policy array (``lam``, ``v_o``, ...)."""
        if key in CORE_ARRAYS:
            return getattr(self, key)
        return self.policy_data[key]

    def __contains__(self, key: object) -> bool:
        return key in CORE_ARRAYS or key in self.policy_data


@dataclass
class EpisodeResult:
    """How one episode went.

    Attributes:
        scenario: scenario name.
        index: run index k (0-based) within this call.
        seed: the run's seed (noise, and the episode draws of generated scenarios).
        policy: the policy's name.
        outcome: ``success`` (every goal, no collision), ``collision`` or ``timeout``.
        goals_reached / num_goals: goals reached in order, and how many there were.
        steps: decisions taken (each lasts dt = 0.2 s).
        path_length: distance driven, metres.
        spl: success weighted by path length (Anderson et al., 2018).
        shortest: straight-line length start -> g1 -> g2 ..., metres (a lower
            bound of the geodesic).
        min_clearance: smallest gap between the robot disc and an obstacle over
            the episode, metres (capped at 1 m by the simulator; <= 0 on a collision).
        mean_speed: path_length / (steps * dt), m/s.
        decision_ms: mean wall time of the policy's ``act()`` per robot decision
            (a batched call's time divided by its batch size, idle slots
            included), milliseconds.
        episode_return: sum of the navigation rewards.
        overrides: steps on which a safety shield replaced the policy's action
            (the policy's ``last["override"]``; 0 without a shield).
        episode: which listed episode ran (``index % len(list)``); equals
            ``index`` for generated scenarios.
        start: start pose (x, y, yaw); goals: the goals in order.
        trace: the recording when run with ``record=True``, else None.
    """

    scenario: str
    index: int
    seed: int
    policy: str
    outcome: str
    goals_reached: int
    num_goals: int
    steps: int
    path_length: float
    spl: float
    shortest: float
    min_clearance: float
    mean_speed: float
    decision_ms: float
    episode_return: float = 0.0
    overrides: int = 0
    episode: int = 0
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goals: tuple[tuple[float, float], ...] = ()
    trace: Trace | None = field(default=None, repr=False, compare=False)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (no trace)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "trace"}
        d["start"] = [float(v) for v in self.start]
        d["goals"] = [[float(x), float(y)] for x, y in self.goals]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], trace: Trace | None = None) -> EpisodeResult:
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)} - {"trace"}
        kw = {k: v for k, v in d.items() if k in names}
        if "start" in kw:
            kw["start"] = tuple(float(v) for v in kw["start"])
        if "goals" in kw:
            kw["goals"] = tuple((float(x), float(y)) for x, y in kw["goals"])
        return cls(**kw, trace=trace)
