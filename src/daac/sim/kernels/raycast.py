"""Ray casting: the exact noiseless lidar scan of one robot, and its noise.

A scan tests each shape only against the beams inside the arc it subtends
(plus one beam of margin each side), then walks the occupancy grid beam by
beam; ``add_noise`` turns exact ranges into what the robot reads.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from daac.sim.kernels.geometry import ray_circle, ray_segment, world_to_grid
from daac.sim.kernels.state import JIT, LidarParams, RobotState, WorldSlots


@nb.njit(**JIT)
def ray_grid(
    ox: float,
    oy: float,
    dx: float,
    dy: float,
    free: np.ndarray,
    gmeta: np.ndarray,
    tmax: float,
) -> float:
    """Distance along the unit ray to the first occupied cell (cells as squares), or inf.

    ``free`` is ``chebyshev_free`` of the grid. The ray walks from block to
    block: in a cell at Chebyshev distance k from any obstacle it jumps to the
    exit of the free (2k - 1)-cell square around it (k = 1 is the plain
    Amanatides-Woo cell step). Every jump ends on a cell boundary, so the entry
    distance of the first occupied cell is exact. Cells outside the grid are free.
    """
    res = gmeta[0]
    c = gmeta[3]
    s = gmeta[4]
    gx, gy = world_to_grid(ox, oy, gmeta)  # cells, from the lower-left corner of cell [0, 0]
    ux = c * dx + s * dy  # the ray's direction, rotated into the grid frame
    uy = -s * dx + c * dy
    h, w = free.shape
    # clip the ray to the grid rectangle [0, w] x [0, h]
    t = 0.0
    t1 = tmax / res
    if ux != 0.0:
        ta = (0.0 - gx) / ux
        tb = (w - gx) / ux
        if ta > tb:
            ta, tb = tb, ta
        t = max(t, ta)
        t1 = min(t1, tb)
    elif gx < 0.0 or gx >= w:
        return np.inf
    if uy != 0.0:
        ta = (0.0 - gy) / uy
        tb = (h - gy) / uy
        if ta > tb:
            ta, tb = tb, ta
        t = max(t, ta)
        t1 = min(t1, tb)
    elif gy < 0.0 or gy >= h:
        return np.inf
    if t > t1:
        return np.inf
    inv_x = 1.0 / ux if ux != 0.0 else np.inf
    inv_y = 1.0 / uy if uy != 0.0 else np.inf
    # the entry cell (a tiny nudge along the ray picks the side of a boundary)
    tm = t + 1e-9
    ix = min(max(int(math.floor(gx + ux * tm)), 0), w - 1)
    iy = min(max(int(math.floor(gy + uy * tm)), 0), h - 1)
    while t <= t1:
        k = np.int64(free[iy, ix])
        if k == 0:
            return t * res
        if ux > 0.0:
            tx = (ix + k - gx) * inv_x
        elif ux < 0.0:
            tx = (ix - k + 1 - gx) * inv_x
        else:
            tx = np.inf
        if uy > 0.0:
            ty = (iy + k - gy) * inv_y
        elif uy < 0.0:
            ty = (iy - k + 1 - gy) * inv_y
        else:
            ty = np.inf
        # leave the block through the nearer side: that index moves by k, the other is
        # read off the exit point but kept inside the block (rounding cannot undo progress)
        if tx < ty:
            t = tx
            jy = int(math.floor(gy + uy * t))
            iy = min(max(jy, iy - k + 1), iy + k - 1)
            ix = ix + k if ux > 0.0 else ix - k
        else:
            t = ty
            jx = int(math.floor(gx + ux * t))
            ix = min(max(jx, ix - k + 1), ix + k - 1)
            iy = iy + k if uy > 0.0 else iy - k
        if ix < 0 or ix >= w or iy < 0 or iy >= h:
            return np.inf
    return np.inf


@nb.njit(**JIT)
def _beam_span(p0: float, p1: float, amin: float, inc: float, nb_: int, spans: np.ndarray) -> int:
    """Beam index ranges covering the shorter arc between robot-frame angles p0, p1.

    Writes up to two inclusive (lo, hi) pairs into ``spans`` and returns how many.
    The ranges are widened by one beam each side so rounding never drops a beam;
    the exact intersection test decides every candidate.
    """
    lo = min(p0, p1)
    hi = max(p0, p1)
    if hi - lo <= math.pi:
        n = 0
        klo = max(int(math.ceil((lo - amin) / inc)) - 1, 0)
        khi = min(int(math.floor((hi - amin) / inc)) + 1, nb_ - 1)
        if klo <= khi:
            spans[0, 0] = klo
            spans[0, 1] = khi
            n = 1
        return n
    # the arc crosses +-pi: [hi, pi] and [-pi, lo]
    n = 0
    klo = max(int(math.ceil((hi - amin) / inc)) - 1, 0)
    khi = min(int(math.floor((math.pi - amin) / inc)) + 1, nb_ - 1)
    if klo <= khi:
        spans[n, 0] = klo
        spans[n, 1] = khi
        n += 1
    klo = max(int(math.ceil((-math.pi - amin) / inc)) - 1, 0)
    khi = min(int(math.floor((lo - amin) / inc)) + 1, nb_ - 1)
    if klo <= khi:
        spans[n, 0] = klo
        spans[n, 1] = khi
        n += 1
    return n


@nb.njit(**JIT)
def cast_scan(
    x: float, y: float, yaw: float, lidar: LidarParams, world: WorldSlots, i: int, out: np.ndarray
) -> None:
    """Exact noiseless ranges of every beam from (x, y, yaw) in slot ``i``'s world,
    capped at ``lidar.range_max`` (no return = max), into ``out``.

    ``lidar.beams`` rows are angle, cos, sin of evenly spaced beams in the robot
    frame. Each shape is tested only against the beams inside the arc it
    subtends (plus one beam of margin each side), which is exact and ~5-10x
    cheaper than testing every beam against every shape.
    """
    beams = lidar.beams
    range_max = lidar.range_max
    segs = world.segs[i]
    nseg = world.nseg[i]
    circs = world.circs[i]
    ncirc = world.ncirc[i]
    use_grid = world.use_grid[i]
    angles = beams[0]
    nbeams = angles.shape[0]
    amin = angles[0]
    inc = (angles[nbeams - 1] - amin) / (nbeams - 1) if nbeams > 1 else 1.0
    cy_ = math.cos(yaw)
    sy_ = math.sin(yaw)
    bc = beams[1]
    bs = beams[2]
    spans = np.empty((2, 2), dtype=np.int64)
    for b in range(nbeams):
        out[b] = range_max
    for k in range(nseg):
        x0 = segs[k, 0]
        y0 = segs[k, 1]
        x1 = segs[k, 2]
        y1 = segs[k, 3]
        ax = x0 - x
        ay = y0 - y
        bx = x1 - x
        by = y1 - y
        # cheap reject: the segment's nearest possible point is beyond range
        if min(abs(ax), abs(bx)) > range_max and ax * bx > 0.0:
            continue
        if min(abs(ay), abs(by)) > range_max and ay * by > 0.0:
            continue
        # endpoint bearings in the robot frame
        p0 = math.atan2(-sy_ * ax + cy_ * ay, cy_ * ax + sy_ * ay)
        p1 = math.atan2(-sy_ * bx + cy_ * by, cy_ * bx + sy_ * by)
        if (
            nbeams == 1
            or abs(abs(p1 - p0) - math.pi) < 1e-9
            or (ax == 0.0 and ay == 0.0)
            or (bx == 0.0 and by == 0.0)
        ):
            spans[0, 0] = 0
            spans[0, 1] = nbeams - 1
            ns = 1
        else:
            ns = _beam_span(p0, p1, amin, inc, nbeams, spans)
        for q in range(ns):
            for b in range(spans[q, 0], spans[q, 1] + 1):
                dx = cy_ * bc[b] - sy_ * bs[b]
                dy = sy_ * bc[b] + cy_ * bs[b]
                t = ray_segment(x, y, dx, dy, x0, y0, x1, y1)
                if t < out[b]:
                    out[b] = t
    for k in range(ncirc):
        cx = circs[k, 0] - x
        cy = circs[k, 1] - y
        r = circs[k, 2]
        dist = math.sqrt(cx * cx + cy * cy)
        if dist - r >= range_max:
            continue
        if dist <= r or nbeams == 1:
            spans[0, 0] = 0
            spans[0, 1] = nbeams - 1
            ns = 1
        else:
            pc = math.atan2(-sy_ * cx + cy_ * cy, cy_ * cx + sy_ * cy)
            half = math.asin(r / dist)
            lo = pc - half
            hi = pc + half
            if lo <= -math.pi or hi > math.pi:  # wrap: _beam_span then sees the +-pi crossing
                lo = math.atan2(math.sin(lo), math.cos(lo))
                hi = math.atan2(math.sin(hi), math.cos(hi))
            ns = _beam_span(lo, hi, amin, inc, nbeams, spans)
        for q in range(ns):
            for b in range(spans[q, 0], spans[q, 1] + 1):
                dx = cy_ * bc[b] - sy_ * bs[b]
                dy = sy_ * bc[b] + cy_ * bs[b]
                t = ray_circle(x, y, dx, dy, circs[k, 0], circs[k, 1], r)
                if t < out[b]:
                    out[b] = t
    if use_grid:
        for b in range(nbeams):
            dx = cy_ * bc[b] - sy_ * bs[b]
            dy = sy_ * bc[b] + cy_ * bs[b]
            t = ray_grid(x, y, dx, dy, world.free, world.gmeta, out[b])
            if t < out[b]:
                out[b] = t


@nb.njit(**JIT)
def add_noise(i: int, robot: RobotState, lidar: LidarParams, off: int) -> None:
    """Robot ``i``'s noisy, clipped ranges: true + std * N(0, 1) on returns, then clip;
    and their minimum.

    The N(0, 1) draws are a window of the lidar's noise table starting at ``off``
    (see ``BatchSim.seed_noise``); a beam with no return reads exactly range_max.
    """
    true_scan = robot.true_scan
    scan = robot.scan
    lowest = lidar.range_max
    for b in range(true_scan.shape[1]):
        r = true_scan[i, b]
        if lidar.noise_std > 0.0 and r < lidar.range_max:
            r = r + lidar.noise_std * lidar.noise_table[off + b]
        r = min(max(r, lidar.range_min), lidar.range_max)
        scan[i, b] = r
        lowest = min(lowest, r)
    robot.min_range[i] = lowest
