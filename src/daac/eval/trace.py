"""Recorded episodes: everything a picture needs, so plots never re-simulate.

A :class:`Trace` holds one episode's time series (poses, actions, scans, the
policy's explanations such as ``lam`` and ``v_o``) and the geometry of its
world. :func:`save_trace` writes it, with the episode's result, to one
``.npz`` file (``np.savez_compressed``; the scalar metadata is a JSON string
stored as a unicode array, so :func:`load_trace` reads it with
``allow_pickle=False``). Writes are atomic.

Time indexing: ``pose``, ``scan``, ``goal``, ``goal_index`` and ``clearance`` have T + 1
rows (before the first decision, then after each step); ``action``,
``reward`` and every policy array have T rows (decision t is taken at
``pose[t]`` and leads to ``pose[t + 1]``).
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from daac.eval._atomic import atomic_open
from daac.sim import constants as C
from daac.sim.world import Circle, Obstacle, Polygon, World

if TYPE_CHECKING:
    from daac.eval.runner import EpisodeResult

TRACE_FORMAT = 1
_CORE = ("pose", "action", "scan", "goal", "goal_index", "reward", "clearance")
_LAST = "last."


@dataclass
class WorldGeometry:
    """A world as plain arrays (what a trace stores).

    Attributes:
        segments: every edge the lidar sees, (S, 4) rows x0, y0, x1, y1 (metres).
        circles: discs, (C, 3) rows cx, cy, r.
        polygons: the filled shapes (boxes, walls, polygons) as vertex arrays (K_i, 2).
        bounds: (xmin, ymin, xmax, ymax) of the enclosing wall, or None.
        map_source: path of the ROS map YAML the world's occupancy grid came from.
    """

    segments: np.ndarray
    circles: np.ndarray
    polygons: list[np.ndarray] = field(default_factory=list)
    bounds: tuple[float, float, float, float] | None = None
    map_source: str | None = None

    @classmethod
    def from_world(cls, world: World) -> WorldGeometry:
        """The geometry of ``world`` (its grid is kept by source path only)."""
        polys = [
            np.asarray(o.vertices(), dtype=np.float64)
            for o in world.obstacles
            if not isinstance(o, Circle)
        ]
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
        )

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
        bare = World.from_arrays(self.segments, self.circles)
        if grid is None:
            return bare
        out = World(obstacles=bare.obstacles, grid=grid)
        out.__dict__["segments"] = bare.segments  # cached_property slot, as BatchSim.world does
        return out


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
        if key in _CORE:
            return getattr(self, key)
        return self.policy_data[key]

    def __contains__(self, key: object) -> bool:
        return key in _CORE or key in self.policy_data


def save_trace(result: EpisodeResult, path: str | Path) -> Path:
    """Write a recorded episode (result + trace) to ``path`` (.npz), atomically."""
    tr = result.trace
    if tr is None:
        raise ValueError("this result has no trace: run the episodes with record=True")
    geo = tr.world
    sizes = np.array([len(p) for p in geo.polygons], dtype=np.int64)
    points = np.concatenate(geo.polygons) if geo.polygons else np.zeros((0, 2))
    arrays: dict[str, np.ndarray] = {k: np.asarray(getattr(tr, k)) for k in _CORE}
    arrays.update(
        goals=np.asarray(tr.goals, dtype=np.float64).reshape(-1, 2),
        angles=np.asarray(tr.angles, dtype=np.float64),
        segments=geo.segments,
        circles=geo.circles,
        polygon_points=points,
        polygon_sizes=sizes,
    )
    for k, v in tr.policy_data.items():
        arrays[_LAST + k] = np.asarray(v)
    meta = {
        "format": TRACE_FORMAT,
        "result": result.to_dict(),
        "trace": {
            "dt": tr.dt,
            "radius": tr.radius,
            "range_max": tr.range_max,
            "c_reach": tr.c_reach,
            "bounds": list(geo.bounds) if geo.bounds is not None else None,
            "map_source": geo.map_source,
            "scenario": tr.scenario,
            "policy": tr.policy,
            "outcome": tr.outcome,
            "index": tr.index,
            "policy_params": tr.policy_params,
        },
    }
    arrays["meta"] = np.array(json.dumps(meta))
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return path


def load_trace(path: str | Path) -> EpisodeResult:
    """Read a file written by :func:`save_trace`: the EpisodeResult with its ``trace``."""
    from daac.eval.runner import EpisodeResult

    with np.load(Path(path), allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta: dict[str, Any] = json.loads(str(data.pop("meta")))
    if meta.get("format") != TRACE_FORMAT:
        raise ValueError(f"{path}: unknown trace format {meta.get('format')!r}")
    tm = meta["trace"]
    sizes = data["polygon_sizes"]
    cuts = np.cumsum(sizes)[:-1] if len(sizes) else []
    polygons = list(np.split(data["polygon_points"], cuts)) if len(sizes) else []
    geo = WorldGeometry(
        segments=data["segments"],
        circles=data["circles"],
        polygons=polygons,
        bounds=tuple(tm["bounds"]) if tm["bounds"] is not None else None,
        map_source=tm["map_source"],
    )
    trace = Trace(
        **{k: data[k] for k in _CORE},
        goals=data["goals"],
        world=geo,
        policy_data={k[len(_LAST) :]: v for k, v in data.items() if k.startswith(_LAST)},
        policy_params={k: float(v) for k, v in tm.get("policy_params", {}).items()},
        dt=float(tm["dt"]),
        radius=float(tm["radius"]),
        angles=data["angles"],
        range_max=float(tm["range_max"]),
        c_reach=float(tm["c_reach"]),
        scenario=tm["scenario"],
        policy=tm["policy"],
        outcome=tm["outcome"],
        index=int(tm["index"]),
    )
    return EpisodeResult.from_dict(meta["result"], trace=trace)
