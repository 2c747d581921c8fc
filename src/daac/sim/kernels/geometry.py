"""Geometry primitives: ray hits on segments and discs, and distances to obstacles.

Everything is float64 and scalar: a function answers for one ray or one
point, so the stepping kernels call them per robot without allocating.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from daac.sim.kernels.state import JIT, WorldSlots


@nb.njit(**JIT)
def ray_segment(
    ox: float, oy: float, dx: float, dy: float, x0: float, y0: float, x1: float, y1: float
) -> float:
    """Distance along the unit ray (ox, oy) + t (dx, dy) to a segment, or inf."""
    ex = x1 - x0
    ey = y1 - y0
    den = dx * ey - dy * ex
    if den == 0.0:
        return np.inf
    ax = x0 - ox
    ay = y0 - oy
    t = (ax * ey - ay * ex) / den
    s = (ax * dy - ay * dx) / den
    if t >= 0.0 and 0.0 <= s <= 1.0:
        return t
    return np.inf


@nb.njit(**JIT)
def ray_circle(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float) -> float:
    """Distance along the unit ray to a disc's boundary; 0 from inside; inf on a miss."""
    px = ox - cx
    py = oy - cy
    c = px * px + py * py - r * r
    if c <= 0.0:
        return 0.0
    b = dx * px + dy * py
    if b >= 0.0:
        return np.inf
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    return -b - math.sqrt(disc)


@nb.njit(**JIT)
def point_segment_distance(
    px: float, py: float, x0: float, y0: float, x1: float, y1: float
) -> float:
    """Euclidean distance from a point to a segment."""
    ex = x1 - x0
    ey = y1 - y0
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = ((px - x0) * ex + (py - y0) * ey) / ll
        t = min(max(t, 0.0), 1.0)
    qx = x0 + t * ex - px
    qy = y0 + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@nb.njit(**JIT)
def chebyshev_free(occ: np.ndarray) -> np.ndarray:
    """Per cell, the Chebyshev distance (in cells, capped at 255) to the nearest
    occupied cell: 0 = occupied. Two-pass chamfer, exact for the L-inf metric.

    The grid ray caster reads this instead of the bare occupancy: from a cell
    at distance k, every cell within k - 1 is free, so the ray may jump to the
    edge of that block at once (exact, and ~5x fewer steps in open space).
    """
    h, w = occ.shape
    big = h + w + 1
    d = np.empty((h, w), dtype=np.int64)
    for iy in range(h):
        for ix in range(w):
            d[iy, ix] = 0 if occ[iy, ix] != 0 else big
    for iy in range(h):
        for ix in range(w):
            v = d[iy, ix]
            if v == 0:
                continue
            if ix > 0:
                v = min(v, d[iy, ix - 1] + 1)
            if iy > 0:
                v = min(v, d[iy - 1, ix] + 1)
                if ix > 0:
                    v = min(v, d[iy - 1, ix - 1] + 1)
                if ix < w - 1:
                    v = min(v, d[iy - 1, ix + 1] + 1)
            d[iy, ix] = v
    for iy in range(h - 1, -1, -1):
        for ix in range(w - 1, -1, -1):
            v = d[iy, ix]
            if v == 0:
                continue
            if ix < w - 1:
                v = min(v, d[iy, ix + 1] + 1)
            if iy < h - 1:
                v = min(v, d[iy + 1, ix] + 1)
                if ix < w - 1:
                    v = min(v, d[iy + 1, ix + 1] + 1)
                if ix > 0:
                    v = min(v, d[iy + 1, ix - 1] + 1)
            d[iy, ix] = v
    out = np.empty((h, w), dtype=np.uint8)
    for iy in range(h):
        for ix in range(w):
            out[iy, ix] = min(d[iy, ix], 255)
    return out


@nb.njit(**JIT)
def world_to_grid(px: float, py: float, gmeta: np.ndarray) -> tuple[float, float]:
    """A world point in the grid frame: units of cells, origin at the lower-left corner of
    cell [0, 0], axes along the map's (``gmeta`` = resolution, origin x, y, cos, sin of
    its yaw; ``queries.grid_arrays``). The one world -> grid transform of the kernels."""
    c = gmeta[3]
    s = gmeta[4]
    wx = px - gmeta[1]
    wy = py - gmeta[2]
    return (c * wx + s * wy) / gmeta[0], (-s * wx + c * wy) / gmeta[0]


@nb.njit(**JIT)
def grid_distance(px: float, py: float, occ: np.ndarray, gmeta: np.ndarray, reach: float) -> float:
    """Distance from a point to the nearest occupied cell within ``reach`` metres, else reach.

    ``occ`` is ``chebyshev_free`` of the grid (0 = occupied)."""
    res = gmeta[0]
    gx, gy = world_to_grid(px, py, gmeta)
    h, w = occ.shape
    rc = reach / res
    jx = int(math.floor(gx))
    jy = int(math.floor(gy))
    if 0 <= jx < w and 0 <= jy < h:
        # an obstacle lies within Chebyshev k of this cell, none within k - 1
        k = np.int64(occ[jy, jx])
        if k >= 1 and k - 1 >= rc:
            return reach
        if k < 255:
            rc = min(rc, (k + 1) * 1.4143)
    ix0 = max(int(math.floor(gx - rc)), 0)
    ix1 = min(int(math.floor(gx + rc)), w - 1)
    iy0 = max(int(math.floor(gy - rc)), 0)
    iy1 = min(int(math.floor(gy + rc)), h - 1)
    best = reach / res
    for iy in range(iy0, iy1 + 1):
        ddy = max(iy - gy, 0.0, gy - (iy + 1))
        if ddy >= best:
            continue
        for ix in range(ix0, ix1 + 1):
            if occ[iy, ix] == 0:
                ddx = max(ix - gx, 0.0, gx - (ix + 1))
                d = math.sqrt(ddx * ddx + ddy * ddy)
                if d < best:
                    best = d
    return best * res


@nb.njit(**JIT)
def clearance_at(px: float, py: float, world: WorldSlots, i: int, reach: float) -> float:
    """Distance from a point to the nearest obstacle surface of slot ``i``, capped at ``reach``."""
    segs = world.segs[i]
    circs = world.circs[i]
    best = reach
    for k in range(world.nseg[i]):
        d = point_segment_distance(px, py, segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3])
        if d < best:
            best = d
    for k in range(world.ncirc[i]):
        d = math.sqrt((px - circs[k, 0]) ** 2 + (py - circs[k, 1]) ** 2) - circs[k, 2]
        if d < best:
            best = max(d, 0.0)
    if world.use_grid[i]:
        d = grid_distance(px, py, world.free, world.gmeta, min(best, 1e3))
        if d < best:
            best = d
    return best
