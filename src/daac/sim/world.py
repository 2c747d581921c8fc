"""Static worlds: obstacle shapes, bounds and an optional occupancy grid.

A :class:`World` is what the lidar sees and the robot can hit. Shapes are
reduced to two primitive arrays the kernels consume: line ``segments``
(polygon edges, bare edges, bounds) and ``circles``. An occupancy grid, if any,
is ray-cast cell by cell (see ``daac.sim.kernels``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from daac.sim.occupancy import OccupancyGrid


@dataclass(frozen=True)
class Circle:
    """A disc obstacle. ``center`` (x, y) and ``radius`` in metres."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Box:
    """A rectangle of ``size`` (width along its x, height along its y) in metres,
    centred at ``center``, rotated by ``yaw`` radians counter-clockwise."""

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0

    def vertices(self) -> np.ndarray:
        """Corners, counter-clockwise, shape (4, 2)."""
        hw, hh = self.size[0] / 2, self.size[1] / 2
        local = np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.asarray(self.center, dtype=np.float64)


@dataclass(frozen=True)
class Polygon:
    """A simple polygon given by its vertices (x, y) in order (either winding)."""

    points: tuple[tuple[float, float], ...]

    def vertices(self) -> np.ndarray:
        return np.asarray(self.points, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class Wall:
    """A straight wall from ``start`` to ``end`` (metres) of ``thickness`` metres,
    modelled as the rectangle swept by the segment."""

    start: tuple[float, float]
    end: tuple[float, float]
    thickness: float = 0.1

    def vertices(self) -> np.ndarray:
        a = np.asarray(self.start, dtype=np.float64)
        b = np.asarray(self.end, dtype=np.float64)
        d = b - a
        n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) or 1.0) * (self.thickness / 2)
        return np.array([a - n, b - n, b + n, a + n])


Obstacle = Circle | Box | Polygon | Wall


def _edges(vertices: np.ndarray) -> np.ndarray:
    """Closed-polygon edges as (K, 4) rows x0, y0, x1, y1."""
    return np.hstack([vertices, np.roll(vertices, -1, axis=0)])


def _inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test, vectorised over points (M, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = vertices[:, 0], vertices[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(crosses & (x < xi), axis=1) % 2 == 1


@dataclass(frozen=True)
class World:
    """Obstacles, optional rectangular bounds and an optional occupancy grid.

    Attributes:
        obstacles: shapes in world coordinates (metres).
        bounds: (xmin, ymin, xmax, ymax) of an enclosing zero-thickness wall,
            or None for an unbounded world.
        grid: an occupancy grid whose occupied (and unknown) cells are obstacles.
        edges: bare line segments (x0, y0, x1, y1), metres: zero-thickness walls
            the lidar sees and the robot hits, with no inside (what is left of
            shapes known only by their edges, e.g. a kernel-written world slot).
    """

    obstacles: tuple[Obstacle, ...] = ()
    bounds: tuple[float, float, float, float] | None = None
    grid: OccupancyGrid | None = field(default=None, compare=False)
    edges: tuple[tuple[float, float, float, float], ...] = ()

    @cached_property
    def segments(self) -> np.ndarray:
        """All polygon edges, bare edges and bound walls, (S, 4) float64 rows x0, y0, x1, y1."""
        parts = [_edges(o.vertices()) for o in self.obstacles if not isinstance(o, Circle)]
        if self.edges:
            parts.append(np.array(self.edges, dtype=np.float64).reshape(-1, 4))
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            parts.append(_edges(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)))
        out = np.vstack(parts) if parts else np.zeros((0, 4))
        out.setflags(write=False)
        return out

    @cached_property
    def circles(self) -> np.ndarray:
        """All discs, (C, 3) float64 rows cx, cy, r."""
        rows = [(*o.center, o.radius) for o in self.obstacles if isinstance(o, Circle)]
        out = np.asarray(rows, dtype=np.float64).reshape(-1, 3)
        out.setflags(write=False)
        return out

    def inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        """True where a point (M, 2) lies inside a shape, an occupied cell or outside bounds
        (bare ``edges`` have no inside)."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        inside = np.zeros(len(pts), dtype=bool)
        for o in self.obstacles:
            if isinstance(o, Circle):
                inside |= np.hypot(*(pts - np.asarray(o.center)).T) <= o.radius
            else:
                inside |= _inside_polygon(pts, o.vertices())
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            inside |= (pts[:, 0] <= x0) | (pts[:, 0] >= x1) | (pts[:, 1] <= y0) | (pts[:, 1] >= y1)
        if self.grid is not None:
            inside |= self.grid.occupied_at(pts)
        return inside

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (M,) from each point to the nearest obstacle surface; 0 inside one."""
        from daac.sim.kernels import clearance_batch

        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        d = clearance_batch(pts, self, np.inf)
        d[self.inside_obstacle(pts)] = 0.0
        return d

    def extent(self) -> tuple[float, float, float, float]:
        """A bounding box (xmin, ymin, xmax, ymax) of the shapes and of a map's free part."""
        xs: list[float] = []
        ys: list[float] = []
        if len(self.segments):
            xs += [self.segments[:, [0, 2]].min(), self.segments[:, [0, 2]].max()]
            ys += [self.segments[:, [1, 3]].min(), self.segments[:, [1, 3]].max()]
        if len(self.circles):
            c = self.circles
            xs += [(c[:, 0] - c[:, 2]).min(), (c[:, 0] + c[:, 2]).max()]
            ys += [(c[:, 1] - c[:, 2]).min(), (c[:, 1] + c[:, 2]).max()]
        if self.grid is not None:
            gx0, gy0, gx1, gy1 = self.grid.free_extent()
            xs += [gx0, gx1]
            ys += [gy0, gy1]
        if not xs:
            return (-5.0, -5.0, 5.0, 5.0)
        return (min(xs), min(ys), max(xs), max(ys))

    @staticmethod
    def from_arrays(
        segments: np.ndarray, circles: np.ndarray, grid: OccupancyGrid | None = None
    ) -> World:
        """A world of bare edges (S, 4), circles (C, 3) and an optional grid, e.g. a kernel slot.

        Its ``segments`` are the given rows, in order; the edges are part of
        the world's identity (``==``, ``hash``) like any obstacle.
        """
        obs = tuple(Circle((float(x), float(y)), float(r)) for x, y, r in circles)
        rows = np.asarray(segments, dtype=np.float64).reshape(-1, 4).tolist()
        edges = tuple((x0, y0, x1, y1) for x0, y0, x1, y1 in rows)
        return World(obstacles=obs, grid=grid, edges=edges)
