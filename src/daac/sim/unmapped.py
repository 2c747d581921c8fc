"""Clutter a static map does not show: discs and boxes drawn per episode on a ROS map.

A robot's global planner plans on its map; people, boxes and chairs are not on
it, and only the local controller's scan shows them. :func:`draw_unmapped`
drops such obstacles onto a map world (``turtlebot3-world-unmapped``,
``bookstore-unmapped``) where they cannot close a passage: each one's centre
lies at least its reach (radius, or a box's half diagonal) + the robot's
diameter + ``wall_gap`` from every occupied map cell and from every other
such obstacle, so every gap it leaves is wider than the robot by ``wall_gap``.
None comes within ``spawn_clear`` of the start or the goal, and the goal is
proven reachable for the robot disc in the full world (the flood fill of the
``cluttered`` suite, :func:`daac.sim.procedural.reaches`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from daac.sim.procedural import reaches
from daac.sim.world import Box, Circle, Obstacle, World

UNMAPPED_DENSITY = 0.2
"""Unmapped obstacles per m^2 of the map's free space (where the robot centre fits):
one per 5 m^2, about the people and boxes of a shop floor, and the density of the
``cluttered`` rooms (0.2 per m^2). Turtlebot3 World (13.3 m^2) gets 3 candidates,
the bookstore (114 m^2) 23; the ones that find no wide enough place are dropped."""


@dataclass(frozen=True)
class UnmappedConfig:
    """How unmapped clutter is drawn (see the module docstring).

    Attributes:
        density: candidate obstacles per m^2 of free space (:data:`UNMAPPED_DENSITY`).
        circle_radius: (min, max) disc radius, metres (Fig. 5's training room).
        box_size: (min, max) box side, metres; yaw uniform (Fig. 5's training room).
        box_fraction: share of candidates that are boxes (Fig. 5's room: 4 of 10).
        wall_gap: every gap an obstacle leaves, to the map or to another one, is
            at least the robot's diameter + this, metres.
        spawn_clear: no obstacle comes within this of the start or goal, metres.
        path_margin: the goal counts as reachable along cells with clearance
            > robot radius + this, metres (half ``wall_gap``). This is tight: in a
            gap of exactly the minimum width (diameter + ``wall_gap``) only its
            midline has that clearance, which the map-resolution lattice may miss,
            so the check can call such a gap closed and redraw a legal clutter,
            which conditions the draws slightly (a pathological map could even run
            out of ``max_draws``). Measured: no redraw at all on episodes 0-199 of
            seeds 0 and 123 of both unmapped suites (800 checks,
            ``ClutterField.reachable`` counted). It is kept as it is: a looser
            margin could change a draw that is redrawn now, and the suites'
            episodes are pinned by validation and the bench.
        tries: placements tried per candidate before it is dropped.
        max_draws: redraws of the whole clutter before giving up (never seen).
    """

    density: float = UNMAPPED_DENSITY
    circle_radius: tuple[float, float] = (0.1, 0.25)
    box_size: tuple[float, float] = (0.2, 0.5)
    box_fraction: float = 0.4
    wall_gap: float = 0.1
    spawn_clear: float = 0.7
    path_margin: float = 0.05
    tries: int = 20
    max_draws: int = 50


class ClearanceCells:
    """Candidate centres for clutter: points (M, 2) on a lattice of spacing ``res`` and
    each one's clearance to the fixed world, for a robot of ``radius``."""

    def __init__(
        self, points: np.ndarray, clearance: np.ndarray, res: float, radius: float
    ) -> None:
        self.points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        self.clearance = np.asarray(clearance, dtype=np.float64).reshape(-1)
        self.res = float(res)
        self.radius = float(radius)

    @cached_property
    def free_area(self) -> float:
        """Area where the robot centre fits (clearance > radius), m^2."""
        return float((self.clearance > self.radius).sum()) * self.res**2

    @cached_property
    def _by_clearance(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell indices sorted by falling clearance, and the clearances ascending (negated)."""
        order = np.argsort(-self.clearance, kind="stable")
        return order, -self.clearance[order]

    def cells_with(self, clearance: float) -> np.ndarray:
        """Indices of the cells whose centre has at least ``clearance`` to the map."""
        order, neg = self._by_clearance
        return order[: int(np.searchsorted(neg, -clearance, side="right"))]


class ClutterField(ClearanceCells):
    """The map side of the draw, computed once per map: a lattice of cell centres at the
    map's resolution and each one's exact clearance to the map (the simulator's own)."""

    def __init__(self, map_world: World, robot_radius: float) -> None:
        assert map_world.grid is not None
        self.world = map_world
        res = float(map_world.grid.resolution)
        x0, y0, x1, y1 = map_world.extent()
        w, h = max(1, math.ceil((x1 - x0) / res)), max(1, math.ceil((y1 - y0) / res))
        self.origin = (float(x0), float(y0))
        self.shape = (h, w)
        jj, ii = np.meshgrid(np.arange(w), np.arange(h))
        centres = (jj.ravel() + 0.5) * res, (ii.ravel() + 0.5) * res
        points = np.column_stack([x0 + centres[0], y0 + centres[1]])
        # 0 inside an occupied cell
        super().__init__(points, map_world.clearance(points), res, robot_radius)

    def cell(self, xy: np.ndarray) -> tuple[int, int]:
        """(row, column) of the lattice cell holding ``xy``, clipped."""
        h, w = self.shape
        j = int(np.clip(math.floor((xy[0] - self.origin[0]) / self.res), 0, w - 1))
        i = int(np.clip(math.floor((xy[1] - self.origin[1]) / self.res), 0, h - 1))
        return i, j

    def reachable(
        self, obstacles: tuple[Obstacle, ...], start: np.ndarray, goal: np.ndarray, inflate: float
    ) -> bool:
        """Is ``goal`` reachable from ``start`` along 4-connected cells whose clearance to
        the map *and* to ``obstacles`` exceeds ``inflate``? (the full world's flood fill)."""
        free = (self.clearance > inflate).reshape(self.shape)
        h, w = self.shape
        for o in obstacles:  # only cells within inflate of a shape change: its window
            c, reach = enclosing_disc(o)
            k = math.ceil((reach + inflate) / self.res) + 1
            (i0, j0) = self.cell(c)
            rows = slice(max(0, i0 - k), min(h, i0 + k + 1))
            cols = slice(max(0, j0 - k), min(w, j0 + k + 1))
            pts = self.points.reshape(h, w, 2)[rows, cols].reshape(-1, 2)
            near = World(obstacles=(o,)).clearance(pts) <= inflate
            free[rows, cols] &= ~near.reshape(free[rows, cols].shape)
        s, g = self.cell(start), self.cell(goal)
        return bool(reaches(free, s[0], s[1], g[0], g[1]))


def enclosing_disc(o: Obstacle) -> tuple[np.ndarray, float]:
    """A disc (centre, radius) holding the shape: a circle itself; else its vertices' mean
    and their largest distance from it (a box: its centre and half diagonal)."""
    if isinstance(o, Circle):
        return np.asarray(o.center, dtype=np.float64), float(o.radius)
    v = o.vertices()
    c = v.mean(axis=0)
    return c, float(np.hypot(*(v - c).T).max())


def _candidate(cfg: UnmappedConfig, rng: np.random.Generator) -> tuple[str, tuple[float, ...]]:
    """One shape's kind and parameters: ("circle", (r,)) or ("box", (w, h, yaw))."""
    if rng.random() < cfg.box_fraction:
        w, h = rng.uniform(*cfg.box_size, size=2)
        return "box", (float(w), float(h), float(rng.uniform(0.0, math.pi)))
    return "circle", (float(rng.uniform(*cfg.circle_radius)),)


def place_clutter(
    cfg: UnmappedConfig, field: ClearanceCells, rng: np.random.Generator, keep_off: np.ndarray
) -> tuple[Obstacle, ...]:
    """One draw of the clutter on ``field``'s cells (before any reachability check): none
    within ``cfg.spawn_clear`` of a point of ``keep_off`` (K, 2)."""
    count = int(round(cfg.density * field.free_area))
    gap = 2 * field.radius + cfg.wall_gap
    jitter = field.res / 2  # a centre moves at most res / sqrt(2) from its cell's centre
    placed: list[tuple[np.ndarray, float, Obstacle]] = []
    for _ in range(count):
        for _try in range(cfg.tries):
            kind, p = _candidate(cfg, rng)
            reach = p[0] if kind == "circle" else 0.5 * math.hypot(p[0], p[1])
            cells = field.cells_with(reach + gap + field.res * math.sqrt(0.5))
            if len(cells) == 0:
                continue
            c = field.points[cells[rng.integers(len(cells))]] + rng.uniform(-jitter, jitter, 2)
            if (np.hypot(*(keep_off - c).T) - reach < cfg.spawn_clear).any():
                continue
            if any(math.dist(c, q) < reach + rq + gap for q, rq, _o in placed):
                continue
            xy = (float(c[0]), float(c[1]))
            o: Obstacle = Circle(xy, p[0]) if kind == "circle" else Box(xy, (p[0], p[1]), p[2])
            placed.append((c, reach, o))
            break
    return tuple(o for _c, _r, o in placed)


def draw_unmapped(
    cfg: UnmappedConfig,
    field: ClutterField,
    rng: np.random.Generator,
    start: np.ndarray,
    goal: np.ndarray,
) -> tuple[Obstacle, ...]:
    """Unmapped obstacles for one episode from ``start`` (x, y) to ``goal`` (x, y), drawn
    from ``rng`` (the rules: module docstring). The goal stays reachable in the full world.

    Raises:
        RuntimeError: no draw in ``cfg.max_draws`` left the goal reachable.
    """
    s, g = np.asarray(start, dtype=np.float64)[:2], np.asarray(goal, dtype=np.float64)[:2]
    inflate = field.radius + cfg.path_margin
    for _ in range(cfg.max_draws):
        obs = place_clutter(cfg, field, rng, np.stack([s, g]))
        if field.reachable(obs, s, g, inflate):
            return obs
    raise RuntimeError("could not place unmapped obstacles that leave the goal reachable")
