"""Numba kernels: ray casting, clearance, diff-drive kinematics, the batched step.

All geometry is float64. A world slot is the arrays a kernel sees for one
robot: ``segs[i, :nseg[i]]`` (x0, y0, x1, y1), ``circs[i, :ncirc[i]]``
(cx, cy, r) and, shared by every slot, an occupancy grid given as ``occ`` =
``chebyshev_free(occupied)`` (H, W uint8, 0 = occupied, row 0 at the lowest y)
with ``gmeta`` = (resolution, ox, oy, cos yaw, sin yaw);
``use_grid[i]`` says whether slot ``i`` sees it.

Each batched kernel exists twice around one per-robot function: a serial loop
for small batches (no thread start-up cost) and a ``parallel=True`` one. (Two
distinct Python functions, so numba's on-disk cache keeps both.)
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
PARALLEL_MIN = 16  # batches at least this big may use the threaded kernels
CLEARANCE_CAP = 1.0  # metres: robot clearance is exact below this, reported as this above


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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
    # world -> grid frame (origin at the lower-left corner of cell [0, 0], units of cells)
    wx = ox - gmeta[1]
    wy = oy - gmeta[2]
    gx = (c * wx + s * wy) / res
    gy = (-s * wx + c * wy) / res
    ux = c * dx + s * dy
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def grid_distance(px: float, py: float, occ: np.ndarray, gmeta: np.ndarray, reach: float) -> float:
    """Distance from a point to the nearest occupied cell within ``reach`` metres, else reach.

    ``occ`` is ``chebyshev_free`` of the grid (0 = occupied)."""
    res = gmeta[0]
    c = gmeta[3]
    s = gmeta[4]
    wx = px - gmeta[1]
    wy = py - gmeta[2]
    gx = (c * wx + s * wy) / res
    gy = (-s * wx + c * wy) / res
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


@nb.njit(**_JIT)
def clearance_at(
    px: float,
    py: float,
    segs: np.ndarray,
    nseg: int,
    circs: np.ndarray,
    ncirc: int,
    use_grid: bool,
    occ: np.ndarray,
    gmeta: np.ndarray,
    reach: float,
) -> float:
    """Distance from a point to the nearest obstacle surface, capped at ``reach``."""
    best = reach
    for k in range(nseg):
        d = point_segment_distance(px, py, segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3])
        if d < best:
            best = d
    for k in range(ncirc):
        d = math.sqrt((px - circs[k, 0]) ** 2 + (py - circs[k, 1]) ** 2) - circs[k, 2]
        if d < best:
            best = max(d, 0.0)
    if use_grid:
        d = grid_distance(px, py, occ, gmeta, min(best, 1e3))
        if d < best:
            best = d
    return best


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def cast_scan(
    x: float,
    y: float,
    yaw: float,
    beams: np.ndarray,
    segs: np.ndarray,
    nseg: int,
    circs: np.ndarray,
    ncirc: int,
    use_grid: bool,
    occ: np.ndarray,
    gmeta: np.ndarray,
    range_max: float,
    out: np.ndarray,
) -> None:
    """Exact noiseless ranges of every beam, capped at ``range_max`` (no return = max).

    ``beams`` is ``LidarConfig.beam_table``: rows angle, cos, sin of evenly
    spaced beams in the robot frame. Each
    shape is tested only against the beams inside the arc it subtends (plus
    one beam of margin each side), which is exact and ~5-10x cheaper than
    testing every beam against every shape.
    """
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
            t = ray_grid(x, y, dx, dy, occ, gmeta, out[b])
            if t < out[b]:
                out[b] = t


@nb.njit(**_JIT)
def integrate_arc(
    x: float, y: float, yaw: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact pose after holding (v, w) for dt seconds (a circular arc, or a line if w = 0)."""
    if abs(w) < 1e-12:
        nx = x + v * dt * math.cos(yaw)
        ny = y + v * dt * math.sin(yaw)
        nyaw = yaw
    else:
        nyaw = yaw + w * dt
        # the chord 2 r sin(w dt / 2) along the mid-arc heading: no cancellation as w -> 0
        half = 0.5 * w * dt
        chord = 2.0 * (v / w) * math.sin(half)
        nx = x + chord * math.cos(yaw + half)
        ny = y + chord * math.sin(yaw + half)
    nyaw = math.atan2(math.sin(nyaw), math.cos(nyaw))
    if nyaw == -math.pi:  # atan2's range is [-pi, pi]; headings live in (-pi, pi]
        nyaw = math.pi
    return nx, ny, nyaw


@nb.njit(**_JIT)
def observe_one(
    i,
    pose,
    beams,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    range_max,
    range_min,
    noise_std,
    noise_table,
    off,
    scan,
    true_scan,
    radius,
    clearance,
    collided,
) -> None:
    """Sense robot ``i`` where it stands: exact ranges into ``true_scan``, noisy and
    clipped ones into ``scan``, its disc clearance and collision flag."""
    c = clearance_at(
        pose[i, 0],
        pose[i, 1],
        segs[i],
        nseg[i],
        circs[i],
        ncirc[i],
        use_grid[i],
        occ,
        gmeta,
        CLEARANCE_CAP + radius,
    )
    clearance[i] = c - radius
    collided[i] = c <= radius
    cast_scan(
        pose[i, 0],
        pose[i, 1],
        pose[i, 2],
        beams,
        segs[i],
        nseg[i],
        circs[i],
        ncirc[i],
        use_grid[i],
        occ,
        gmeta,
        range_max,
        true_scan[i],
    )
    add_noise(i, true_scan, scan, range_min, range_max, noise_std, noise_table, off)


@nb.njit(**_JIT)
def observe_serial(
    idx,
    pose,
    beams,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    radius,
    clearance,
    collided,
) -> None:
    """Sense the robots in ``idx`` in turn."""
    for j in range(idx.shape[0]):
        observe_one(
            idx[j],
            pose,
            beams,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off[j],
            scan,
            true_scan,
            radius,
            clearance,
            collided,
        )


@nb.njit(parallel=True, **_JIT)
def observe_parallel(
    idx,
    pose,
    beams,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    radius,
    clearance,
    collided,
) -> None:
    """Sense the robots in ``idx`` over numba's threads."""
    for j in nb.prange(idx.shape[0]):
        observe_one(
            idx[j],
            pose,
            beams,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off[j],
            scan,
            true_scan,
            radius,
            clearance,
            collided,
        )


@nb.njit(**_JIT)
def add_noise(i, true_scan, scan, range_min, range_max, noise_std, noise_table, off) -> None:
    """Noisy, clipped ranges: true + std * N(0, 1) on returns, then clip to the range.

    The N(0, 1) draws are a window of the slot's noise table starting at ``off``
    (see ``BatchSim``); a beam with no return reads exactly range_max.
    """
    for b in range(true_scan.shape[1]):
        r = true_scan[i, b]
        if noise_std > 0.0 and r < range_max:
            r = r + noise_std * noise_table[off + b]
        scan[i, b] = min(max(r, range_min), range_max)


@nb.njit(**_JIT)
def move_and_sense(
    i,
    a,
    action_table,
    dt,
    radius,
    pose,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
) -> float:
    """One robot, one decision step: arc-integrate, re-scan, and return the clearance
    between its disc and the nearest obstacle (<= 0 is a collision; capped at CLEARANCE_CAP)."""
    nx, ny, nyaw = integrate_arc(
        pose[i, 0], pose[i, 1], pose[i, 2], action_table[a, 0], action_table[a, 1], dt
    )
    pose[i, 0] = nx
    pose[i, 1] = ny
    pose[i, 2] = nyaw
    c = clearance_at(
        nx,
        ny,
        segs[i],
        nseg[i],
        circs[i],
        ncirc[i],
        use_grid[i],
        occ,
        gmeta,
        CLEARANCE_CAP + radius,
    )
    cast_scan(
        nx,
        ny,
        nyaw,
        beams,
        segs[i],
        nseg[i],
        circs[i],
        ncirc[i],
        use_grid[i],
        occ,
        gmeta,
        range_max,
        true_scan[i],
    )
    add_noise(i, true_scan, scan, range_min, range_max, noise_std, noise_table, noise_off)
    return c - radius


@nb.njit(**_JIT)
def _step_one(
    i,
    actions,
    action_table,
    dt,
    radius,
    pose,
    active,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    collided,
    clearance,
) -> None:
    if active[i]:
        c = move_and_sense(
            i,
            actions[i],
            action_table,
            dt,
            radius,
            pose,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            beams,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off[i],
            scan,
            true_scan,
        )
        clearance[i] = c
        collided[i] = c <= 0.0


@nb.njit(**_JIT)
def step_serial(
    actions,
    action_table,
    dt,
    radius,
    pose,
    active,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    collided,
    clearance,
) -> None:
    """Move every active robot one decision step, check collision, re-scan.

    ``clearance`` receives the distance from the robot's surface to the nearest
    obstacle (negative = overlap; capped at CLEARANCE_CAP); ``collided`` is clearance <= 0.
    """
    for i in range(pose.shape[0]):
        _step_one(
            i,
            actions,
            action_table,
            dt,
            radius,
            pose,
            active,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            beams,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off,
            scan,
            true_scan,
            collided,
            clearance,
        )


@nb.njit(parallel=True, **_JIT)
def step_parallel(
    actions,
    action_table,
    dt,
    radius,
    pose,
    active,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    collided,
    clearance,
) -> None:
    """``step_serial`` over numba's threads."""
    for i in nb.prange(pose.shape[0]):
        _step_one(
            i,
            actions,
            action_table,
            dt,
            radius,
            pose,
            active,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            beams,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off,
            scan,
            true_scan,
            collided,
            clearance,
        )


@nb.njit(**_JIT)
def _clearance_points(points, segs, nseg, circs, ncirc, use_grid, occ, gmeta, reach, out):
    for j in range(points.shape[0]):
        out[j] = clearance_at(
            points[j, 0], points[j, 1], segs, nseg, circs, ncirc, use_grid, occ, gmeta, reach
        )


EMPTY_GRID = np.full((1, 1), 255, dtype=np.uint8)
EMPTY_GMETA = np.array([1.0, 0.0, 0.0, 1.0, 0.0])


def grid_arrays(grid) -> tuple[np.ndarray, np.ndarray]:
    """(chebyshev_free, gmeta) of an OccupancyGrid, computed once per grid object."""
    if grid is None:
        return EMPTY_GRID, EMPTY_GMETA
    cached = grid.__dict__.get("_kernel_free")
    if cached is None:
        occ, gmeta = grid.kernel_arrays()
        cached = (chebyshev_free(occ), gmeta)
        grid.__dict__["_kernel_free"] = cached  # frozen dataclass: cache beside its fields
    return cached


def clearance_batch(points: np.ndarray, world, reach: float = np.inf) -> np.ndarray:
    """Distance from each point (M, 2) to the nearest obstacle surface of ``world``."""
    occ, gmeta = grid_arrays(world.grid)
    out = np.empty(len(points))
    _clearance_points(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(world.segments),
        len(world.segments),
        np.ascontiguousarray(world.circles),
        len(world.circles),
        world.grid is not None,
        occ,
        gmeta,
        min(reach, 1e9),
        out,
    )
    return out


def beam_table(angles: np.ndarray) -> np.ndarray:
    """Rows angle, cos, sin of beam angles (robot frame): the ``beams`` kernels take."""
    a = np.asarray(angles, dtype=np.float64)
    return np.ascontiguousarray(np.stack([a, np.cos(a), np.sin(a)]))


def scan_world(world, poses: np.ndarray, angles: np.ndarray, range_max: float) -> np.ndarray:
    """Exact noiseless scans (M, beams) of ``world`` from poses (M, 3): the reference path."""
    poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
    m = len(poses)
    occ, gmeta = grid_arrays(world.grid)
    segs = np.broadcast_to(world.segments, (m, *world.segments.shape))
    circs = np.broadcast_to(world.circles, (m, *world.circles.shape))
    nseg = np.full(m, len(world.segments), dtype=np.int64)
    ncirc = np.full(m, len(world.circles), dtype=np.int64)
    use_grid = np.full(m, world.grid is not None)
    true_scan = np.empty((m, len(angles)))
    scan = np.empty((m, len(angles)))
    fn = observe_parallel if m >= PARALLEL_MIN else observe_serial
    fn(
        np.arange(m),
        poses,
        beam_table(angles),
        np.ascontiguousarray(segs),
        nseg,
        np.ascontiguousarray(circs),
        ncirc,
        use_grid,
        occ,
        gmeta,
        float(range_max),
        0.0,
        0.0,
        np.zeros(1),
        np.zeros(m, dtype=np.int64),
        scan,
        true_scan,
        0.0,
        np.empty(m),
        np.empty(m, dtype=np.bool_),
    )
    return true_scan
