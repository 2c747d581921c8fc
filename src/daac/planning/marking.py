"""An obstacle layer: lidar returns marked in one robot's copy of a costmap (``mark_scan``).

Nav2's global costmap marks what the lidar sees on top of the static map; here
each robot behind ``--planner astar`` with ``PlannerConfig.mark_scan`` gets its
own copy of the map's :class:`~daac.planning.costmap.Costmap` for one episode,
and every scan marks its returns in it. A return within ``map_tolerance`` of
one of the map's own obstacles (its cell's map clearance; half a cell
diagonal plus three noise deviations) is the map's and marks nothing: the map
holds that obstacle exactly, and marking it again would only grow it by the
cell rounding (and take ~9x the time). Any other return marks the cell
holding it;
every cell within ``robot_radius + inflation`` of that cell's centre becomes
lethal, and the cells beyond keep the map's decaying cost measured from the
nearer of the map's obstacles and the marked cells (the costmap's clearance is
lowered to the distance to the marked cell centre, and the costs are
recomputed from it, as the map's were). No clearing or decay: the obstacles the
suites add are static, so a mark stays for the episode.
"""

from __future__ import annotations

import copy
import math

import numba as nb
import numpy as np

from daac.errors import DaacInputError
from daac.planning.costmap import Costmap
from daac.runtime.path import densify
from daac.sim.config import LidarConfig

#: Bytes one robot's marked costmap copy takes a cell (three float64 arrays, an int64
#: stamp and a bool: :class:`ScanMarks`).
MARK_BYTES_PER_CELL = 33
#: Most bytes the robots' marked copies may take together (one a robot stepped at once).
MAX_MARK_BYTES = 4 * 2**30


def check_marks_memory(robots: int, base: Costmap) -> None:
    """Refuse ``robots`` marked copies of ``base`` past MAX_MARK_BYTES: on a large map a
    batch of 64 copies took tens of GB (a MemoryError traceback, or the OOM killer)."""
    h, w = base.shape
    each = h * w * MARK_BYTES_PER_CELL
    if robots * each <= MAX_MARK_BYTES:
        return
    raise DaacInputError(
        f"{robots} robots stepped at once would each keep a marked copy of the {w} x {h}"
        f" costmap: {robots * each / 2**30:.1f} GB",
        field="--planner-mark-scan",
        expected=f"--batch {max(1, MAX_MARK_BYTES // each)} or less on this map"
        f" ({each / 2**20:.0f} MB a robot, at most {MAX_MARK_BYTES / 2**30:g} GB in all)",
    )


MARK_REACH = 1.5
"""Marks lower the clearance this far beyond the lethal distance, metres (the extra cost
there is ``cost_weight * exp(-cost_scaling * 1.5)``, 1% of the weight)."""


@nb.njit(cache=True)
def _mark(
    clear: np.ndarray,
    cost: np.ndarray,
    kcost: np.ndarray,
    fresh: np.ndarray,
    hit: np.ndarray,
    ci: np.ndarray,
    cj: np.ndarray,
    stamp: int,
    known: np.ndarray,
    tol: float,
    res: float,
    lethal: float,
    hard: float,
    weight: float,
    scaling: float,
    reach: float,
) -> int:
    """Mark cells (ci, cj); return how many cells became lethal. ``fresh`` gets ``stamp``
    on each of them; ``hit`` remembers marked cells so a return is marked once; a cell
    whose map clearance ``known`` is at most ``tol`` is the map's and not marked."""
    h, w = clear.shape
    k = int(math.ceil(reach / res))
    newly = 0
    for m in range(len(ci)):
        pi, pj = ci[m], cj[m]
        if pi < 0 or pi >= h or pj < 0 or pj >= w or hit[pi, pj] or known[pi, pj] <= tol:
            continue
        hit[pi, pj] = True
        for i in range(max(0, pi - k), min(h, pi + k + 1)):
            for j in range(max(0, pj - k), min(w, pj + k + 1)):
                d = math.hypot(i - pi, j - pj) * res
                if d > reach or d >= clear[i, j]:
                    continue
                clear[i, j] = d
                extra = 1.0 + weight * math.exp(-scaling * (d - lethal))
                if d <= lethal:
                    if math.isfinite(cost[i, j]):
                        fresh[i, j] = stamp
                        newly += 1
                    cost[i, j] = math.inf
                else:
                    cost[i, j] = extra
                kcost[i, j] = math.inf if d <= hard else extra
    return newly


class ScanMarks:
    """One robot's costmap for one episode, with its scans marked (see the module docs).

    ``costmap`` is a copy of the map's (its arrays are this robot's own); the
    map's costmap is never written. ``stamp`` counts :meth:`mark` calls, and
    ``fresh`` holds, per cell, the stamp of the call that made it lethal
    (0: the map's lethal cells and cells never made lethal). ``map_tolerance``
    (metres): returns this close to the map's obstacles are the map's.
    """

    def __init__(self, base: Costmap, lidar: LidarConfig) -> None:
        cm = copy.copy(base)
        cm.clearance = base.clearance.copy()
        cm.cost = base.cost.copy()
        cm.kinematic_cost = base.kinematic_cost.copy()
        cm._to_go = {}
        self.costmap = cm
        self.lidar = lidar
        self._known = base.clearance  # the map's own clearance (read only)
        self.map_tolerance = base.resolution * math.sqrt(0.5) + 3.0 * lidar.noise_std
        self._cos, self._sin = np.cos(lidar.angles), np.sin(lidar.angles)
        self.fresh = np.zeros(cm.shape, dtype=np.int64)
        self.hit = np.zeros(cm.shape, dtype=np.bool_)
        self.stamp = 0

    def points(self, pose: np.ndarray, scan: np.ndarray) -> np.ndarray:
        """World points (M, 2) of the valid returns of ``scan`` (beams,) from ``pose``
        (x, y, yaw): finite, > 0 and short of ``range_max`` (no return reads it)."""
        r = np.asarray(scan, dtype=np.float64).reshape(-1)
        if r.shape != (self.lidar.beams,):
            raise ValueError(f"scan must have {self.lidar.beams} beams, got {r.shape}")
        x, y, yaw = (float(v) for v in pose[:3])
        ok = np.isfinite(r) & (r > 0) & (r < self.lidar.range_max - 1e-6)
        c, s = math.cos(yaw), math.sin(yaw)
        bx = self._cos[ok] * c - self._sin[ok] * s
        by = self._cos[ok] * s + self._sin[ok] * c
        return np.column_stack([x + r[ok] * bx, y + r[ok] * by])

    def mark(self, pose: np.ndarray, scan: np.ndarray) -> int:
        """Mark one scan's returns; the number of cells that became lethal."""
        self.stamp += 1
        pts = self.points(pose, scan)
        cm = self.costmap
        res = cm.resolution
        cj = np.floor((pts[:, 0] - cm.origin[0]) / res).astype(np.int64)
        ci = np.floor((pts[:, 1] - cm.origin[1]) / res).astype(np.int64)
        cfg = cm.config
        hard = cfg.robot_radius + res * math.sqrt(0.5)  # as Costmap.kinematic_cost
        newly = int(
            _mark(
                cm.clearance, cm.cost, cm.kinematic_cost, self.fresh, self.hit, ci, cj,
                self.stamp, self._known, self.map_tolerance, res, cfg.lethal_distance, hard,
                cfg.cost_weight, cfg.cost_scaling, cfg.lethal_distance + MARK_REACH,
            )
        )  # fmt: skip
        if newly:
            cm._to_go = {}  # the kinematic planner's cost-to-go is stale
        return newly

    def crosses_fresh(self, path: np.ndarray) -> bool:
        """Whether the world points ``path`` (M, 2) fall in a cell the last :meth:`mark`
        made lethal (the path is sampled every half cell between its points)."""
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(p) == 0 or self.stamp == 0:
            return False
        cm = self.costmap
        p = densify(p, cm.resolution / 2)
        h, w = cm.shape
        j = np.clip(np.floor((p[:, 0] - cm.origin[0]) / cm.resolution), 0, w - 1).astype(np.intp)
        i = np.clip(np.floor((p[:, 1] - cm.origin[1]) / cm.resolution), 0, h - 1).astype(np.intp)
        return bool((self.fresh[i, j] == self.stamp).any())
