"""A* on an 8-connected grid of per-metre traversal costs (numba).

No library of the project does this: scipy and scikit-image (whose ``MCP``
would) are not dependencies, and pulling them in for one search is more than
these ~60 lines, which the tests check against an independent Dijkstra.
"""

from __future__ import annotations

import heapq
import math

import numba as nb
import numpy as np

ESCAPE_COST = 1e3
"""Per-metre cost of a lethal cell on the way out of one (a start inside the inflation)."""

_DI = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
_DJ = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)


@nb.njit(cache=True)
def _search(
    cost: np.ndarray,
    clear: np.ndarray,
    si: int,
    sj: int,
    gi: int,
    gj: int,
    res: float,
    radius: float,
    di: np.ndarray,
    dj: np.ndarray,
) -> np.ndarray:
    h, w = cost.shape
    n = h * w
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    s = si * w + sj
    goal = gi * w + gj
    g[s] = 0.0
    heap = [(0.0, s)]
    diag = math.sqrt(2.0)
    while len(heap) > 0:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == goal:
            break
        ui, uj = u // w, u % w
        u_lethal = not math.isfinite(cost[ui, uj])
        for k in range(8):
            vi, vj = ui + di[k], uj + dj[k]
            if vi < 0 or vi >= h or vj < 0 or vj >= w:
                continue
            c = cost[vi, vj]
            if not math.isfinite(c):
                # a lethal cell is entered only from another on the way out of the
                # inflation: one the robot disc fits in (clearance beyond its radius),
                # or, with no radius given, one of larger clearance
                fits = clear[vi, vj] > radius if radius >= 0 else clear[vi, vj] > clear[ui, uj]
                if not (u_lethal and fits):
                    continue
                c = ESCAPE_COST
            # diagonal: never cut the corner of a lethal cell (unless climbing out of one)
            corner_free = math.isfinite(cost[ui, vj]) and math.isfinite(cost[vi, uj])
            if k >= 4 and not corner_free and not u_lethal:
                continue
            step = res * (diag if k >= 4 else 1.0) * c
            v = vi * w + vj
            nd = g[u] + step
            if nd < g[v]:
                g[v] = nd
                parent[v] = u
                ai, aj = abs(vi - gi), abs(vj - gj)
                hh = res * (max(ai, aj) + (diag - 1.0) * min(ai, aj))  # octile, cost >= 1
                heapq.heappush(heap, (nd + hh, v))
    if not closed[goal]:
        return np.zeros((0, 2), dtype=np.int64)
    m = 0
    v = goal
    while v != -1:
        m += 1
        v = parent[v]
    out = np.empty((m, 2), dtype=np.int64)
    v = goal
    for k in range(m - 1, -1, -1):
        out[k, 0] = v // w
        out[k, 1] = v % w
        v = parent[v]
    return out


def astar(
    cost: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    resolution: float = 1.0,
    clearance: np.ndarray | None = None,
    radius: float | None = None,
) -> np.ndarray:
    """Least-cost 8-connected path of cells (M, 2) rows (i, j) from ``start`` to ``goal``.

    Args:
        cost: (H, W) per-metre traversal cost, >= 1; ``inf`` marks a lethal cell.
        start / goal: (row, column) cells.
        resolution: cell edge, metres (a step costs its length times the cost
            of the cell it enters).
        clearance: (H, W) distance to the nearest obstacle; a search starting in
            a lethal cell may cross lethal cells whose clearance grows, at
            :data:`ESCAPE_COST` per metre, so a robot inside the inflation gets
            a way out. None: lethal cells are never entered.

    Returns:
        The cells from start to goal inclusive, or an empty (0, 2) array when
        the goal cannot be reached (or is lethal). Diagonal steps never pass
        between two cells one of which is lethal.
    """
    c = np.ascontiguousarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost must be 2-D, got shape {c.shape}")
    if np.any(c < 1.0):
        raise ValueError("costs must be >= 1 (the heuristic assumes it)")
    h, w = c.shape
    for name, (i, j) in (("start", start), ("goal", goal)):
        if not (0 <= i < h and 0 <= j < w):
            raise ValueError(f"{name} {(i, j)} is outside the {h} x {w} grid")
    if not math.isfinite(c[goal]):
        return np.zeros((0, 2), dtype=np.int64)
    clear = np.zeros_like(c) if clearance is None else np.ascontiguousarray(clearance, np.float64)
    si, sj = int(start[0]), int(start[1])
    r = -1.0 if radius is None else float(radius)
    return _search(c, clear, si, sj, int(goal[0]), int(goal[1]), float(resolution), r, _DI, _DJ)
