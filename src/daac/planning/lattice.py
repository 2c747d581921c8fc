"""A kinematic planner: hybrid A* over the robot's own actions (numba).

The grid A* (:mod:`daac.planning.astar`) ignores the heading, so with Table 1
(no turn in place, a 0.33 m turning radius) its path often starts behind the
robot, in a passage too narrow to turn round in. This search, like Nav2's
Smac hybrid-A* planner, expands continuous poses (x, y, theta) by motion
primitives, which here are the robot's actions: each driving action follows
its arc for ``step`` metres, each turn in place (v = 0) turns one heading bin;
stop is never a primitive. A pose is kept once per (cell, heading bin). A
primitive may not end on or cross a lethal cell, except that a search starting
inside the inflation may cross lethal cells whose clearance exceeds the robot
radius, at :data:`~daac.planning.astar.ESCAPE_COST` per metre, to get out.
Cost is time at the fastest speed (arc time times that speed) times the cell
cost, so a slow sharp turn costs more than the same length straight; the
heuristic is the grid's cost-to-go from the goal (a Dijkstra field).
"""

from __future__ import annotations

import heapq
import math

import numba as nb
import numpy as np

from daac.planning.astar import ESCAPE_COST

HEADING_BINS = 32
"""Heading bins of the closed set (one in-place turn primitive turns one bin)."""
STEP = 0.1
"""Metres a driving primitive covers (two map cells of 5 cm)."""


@nb.njit(cache=True)
def _cost_at(
    cost: np.ndarray,
    clear: np.ndarray,
    x: float,
    y: float,
    x0: float,
    y0: float,
    res: float,
    radius: float,
) -> tuple[float, bool]:
    """(per-metre cost, lethal) at world point (x, y); off the lattice is lethal."""
    h, w = cost.shape
    j = int(math.floor((x - x0) / res))
    i = int(math.floor((y - y0) / res))
    if i < 0 or i >= h or j < 0 or j >= w:
        return math.inf, True
    c = cost[i, j]
    if math.isfinite(c):
        return c, False
    if clear[i, j] > radius:
        return ESCAPE_COST, True
    return math.inf, True


@nb.njit(cache=True)
def cost_to_go(
    cost: np.ndarray, clear: np.ndarray, gi: int, gj: int, res: float, radius: float
) -> np.ndarray:
    """Least cost (per-metre cost x length) from every cell to the goal cell (8-connected)."""
    h, w = cost.shape
    dist = np.full((h, w), np.inf)
    dist[gi, gj] = 0.0
    heap = [(0.0, gi * w + gj)]
    diag = math.sqrt(2.0)
    while len(heap) > 0:
        d, u = heapq.heappop(heap)
        ui, uj = u // w, u % w
        if d > dist[ui, uj]:
            continue
        cu = cost[ui, uj]
        if not math.isfinite(cu):
            cu = ESCAPE_COST if clear[ui, uj] > radius else math.inf
        if not math.isfinite(cu):
            continue
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                vi, vj = ui + di, uj + dj
                if vi < 0 or vi >= h or vj < 0 or vj >= w:
                    continue
                nd = d + res * (diag if di != 0 and dj != 0 else 1.0) * cu
                if nd < dist[vi, vj]:
                    dist[vi, vj] = nd
                    heapq.heappush(heap, (nd, vi * w + vj))
    return dist


@nb.njit(cache=True)
def _search(
    cost: np.ndarray,
    clear: np.ndarray,
    h2: np.ndarray,
    x0: float,
    y0: float,
    res: float,
    radius: float,
    sx: float,
    sy: float,
    st: float,
    gx: float,
    gy: float,
    tol: float,
    prims: np.ndarray,
    vmax: float,
    budget: int,
) -> np.ndarray:
    h, w = cost.shape
    k_bins = HEADING_BINS
    best = np.full(h * w * k_bins, np.inf)
    cap = budget + 16
    nx = np.empty(cap)
    ny = np.empty(cap)
    nt = np.empty(cap)
    ng = np.empty(cap)
    npar = np.full(cap, -1, dtype=np.int64)
    nx[0], ny[0], nt[0], ng[0] = sx, sy, st, 0.0
    n = 1
    heap = [(0.0, 0)]
    found = -1
    m = prims.shape[0]
    while len(heap) > 0 and n < budget:
        _, u = heapq.heappop(heap)
        x, y, t, g = nx[u], ny[u], nt[u], ng[u]
        if math.hypot(x - gx, y - gy) <= tol:
            found = u
            break
        _, u_lethal = _cost_at(cost, clear, x, y, x0, y0, res, radius)
        for p in range(m):
            v, om, dur = prims[p, 0], prims[p, 1], prims[p, 2]
            k = 4 if v != 0.0 else 1
            ok = True
            acc = 0.0
            px, py, pt = x, y, t
            for s in range(1, k + 1):
                tau = dur * s / k
                if abs(om) > 1e-9:
                    qt = t + om * tau
                    qx = x + v / om * (math.sin(qt) - math.sin(t))
                    qy = y - v / om * (math.cos(qt) - math.cos(t))
                else:
                    qt = t
                    qx = x + v * tau * math.cos(t)
                    qy = y + v * tau * math.sin(t)
                c, lethal = _cost_at(cost, clear, qx, qy, x0, y0, res, radius)
                if not math.isfinite(c) or (lethal and not u_lethal):
                    ok = False
                    break
                acc += c * (dur / k)
                px, py, pt = qx, qy, qt
            if not ok:
                continue
            ng_ = g + acc * vmax
            pt = math.atan2(math.sin(pt), math.cos(pt))
            j = int(math.floor((px - x0) / res))
            i = int(math.floor((py - y0) / res))
            b = int(math.floor((pt + math.pi) / (2 * math.pi) * k_bins)) % k_bins
            key = (i * w + j) * k_bins + b
            if ng_ >= best[key]:
                continue
            best[key] = ng_
            nx[n], ny[n], nt[n], ng[n], npar[n] = px, py, pt, ng_, u
            heapq.heappush(heap, (ng_ + h2[i, j], n))
            n += 1
            if n >= budget:
                break
    if found < 0:
        return np.zeros((0, 3))
    count = 0
    v_ = found
    while v_ != -1:
        count += 1
        v_ = npar[v_]
    out = np.empty((count, 3))
    v_ = found
    for q in range(count - 1, -1, -1):
        out[q, 0], out[q, 1], out[q, 2] = nx[v_], ny[v_], nt[v_]
        v_ = npar[v_]
    return out


def primitives(actions: np.ndarray, step: float = STEP) -> np.ndarray:
    """Motion primitives (P, 3) rows (v, w, duration s) of an action table (K, 2).

    A driving action (v != 0) runs ``step`` metres; a turn in place (v = 0,
    w != 0) turns one heading bin; stop (v = w = 0) is dropped.
    """
    out = []
    for v, w in np.asarray(actions, dtype=np.float64).reshape(-1, 2):
        if v != 0.0:
            out.append((v, w, step / abs(v)))
        elif w != 0.0:
            out.append((0.0, w, (2 * math.pi / HEADING_BINS) / abs(w)))
    if not out:
        raise ValueError("the action table has no motion to plan with")
    return np.asarray(out, dtype=np.float64)


def hybrid_astar(
    cost: np.ndarray,
    clearance: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    start: np.ndarray,
    goal: np.ndarray,
    actions: np.ndarray,
    *,
    radius: float,
    tolerance: float,
    heuristic: np.ndarray | None = None,
    budget: int = 300_000,
) -> np.ndarray | None:
    """Poses (M, 3) rows (x, y, theta) from ``start`` (x, y, theta) to within ``tolerance``
    of ``goal`` (x, y), driven by ``actions``' primitives; None if none was found
    within ``budget`` expanded poses.

    ``heuristic`` is :func:`cost_to_go` of the goal cell (computed if None).
    """
    c = np.ascontiguousarray(cost, dtype=np.float64)
    cl = np.ascontiguousarray(clearance, dtype=np.float64)
    prims = primitives(actions)
    vmax = float(np.abs(prims[:, 0]).max()) or float(np.abs(prims[:, 1]).max())
    x0, y0 = float(origin[0]), float(origin[1])
    h, w = c.shape
    gj = int(np.clip(math.floor((goal[0] - x0) / resolution), 0, w - 1))
    gi = int(np.clip(math.floor((goal[1] - y0) / resolution), 0, h - 1))
    h2 = cost_to_go(c, cl, gi, gj, resolution, radius) if heuristic is None else heuristic
    sx, sy, st = (float(v) for v in np.asarray(start, dtype=np.float64)[:3])
    out = _search(
        c, cl, h2, x0, y0, float(resolution), float(radius), sx, sy, st,
        float(goal[0]), float(goal[1]), float(tolerance), prims, vmax, int(budget),
    )  # fmt: skip
    return None if len(out) == 0 else out
