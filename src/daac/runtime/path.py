"""A lookahead point on a path (pure pursuit's carrot): numpy only, so a robot runs it.

Both path followers use :class:`PathFollower`: the simulator's global planner
(``daac.planning.follow``, ``--planner astar``) and the robot bridge's
(``daac.bridge.NavBridge.on_path``, a ROS global planner's nav_msgs/Path). It
projects the robot onto the nearest path *vertex*, so a path must be dense (a
planner's grid path is; :func:`densify` makes a sparse one so).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

LOOKAHEAD: float = 2.0  # metres; benchmarks/ablate_planner.py on validation episodes
REPLAN_DISTANCE: float = 0.5  # metres off the path at which the robot has strayed
PATH_STEP: float = 0.05  # metres: densify's longest segment (a 5 cm costmap's cell)
ROTATE_TO_PATH: float = math.pi / 4
"""Radians: the rotation shim's threshold (Nav2's default ``angular_dist_threshold``): a new
path whose carrot bears more than this is turned to in place first, where the robot can
(both followers; on by default since session 23's rule, docs/TRAINING.md)."""

Visible = Callable[[np.ndarray, np.ndarray], np.ndarray]


class PathFollower:
    """Track progress along one path and hand out the point ``lookahead`` metres ahead.

    The robot is projected onto the nearest path vertex at or after its last
    projection (searched within ``lookahead + 2 * replan_distance`` of arc
    length, so a path that doubles back is not short-cut); it has *strayed*
    when that vertex is farther than ``replan_distance``. With a ``visible``
    test (e.g. :meth:`~daac.planning.costmap.Costmap.visible`) the carrot is the
    farthest point within ``lookahead`` whose straight line from the robot is
    clear, so a carrot never lies across a corner the robot would cut.
    ``turning`` (one value per path point, radians) is the driven turning
    accumulated along a kinematic path; the carrot then lies no more than
    ``turn_limit`` of it past the projection, so it is never handed out from
    beyond the far side of a loop.
    """

    def __init__(
        self,
        path: np.ndarray,
        lookahead: float,
        replan_distance: float,
        turning: np.ndarray | None = None,
        turn_limit: float = math.inf,
    ) -> None:
        self.path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(self.path) == 0:
            raise ValueError("empty path")
        n = len(self.path)
        self.turning = np.zeros(n) if turning is None else np.asarray(turning, np.float64)
        if self.turning.shape != (n,):
            raise ValueError(f"turning must have one value per path point ({n})")
        self.turn_limit = float(turn_limit)
        seg = np.hypot(*np.diff(self.path, axis=0).T) if len(self.path) > 1 else np.zeros(0)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.lookahead = float(lookahead)
        self.replan_distance = float(replan_distance)
        self.k = 0

    @property
    def length(self) -> float:
        """Arc length of the whole path, metres."""
        return float(self.s[-1])

    def update(
        self, xy: np.ndarray, visible: Visible | None = None
    ) -> tuple[np.ndarray, bool, float]:
        """Project the robot at ``xy``; return (carrot xy, strayed, arc length left)."""
        p = np.asarray(xy, dtype=np.float64)[:2]
        reach = self.s[self.k] + self.lookahead + 2 * self.replan_distance
        hi = max(self.k + 1, int(np.searchsorted(self.s, reach, side="right")))
        d = np.hypot(*(self.path[self.k : hi] - p).T)
        j = int(np.argmin(d))
        self.k += j
        strayed = bool(d[j] > self.replan_distance)
        return self._carrot(p, visible), strayed, float(self.s[-1] - self.s[self.k])

    def _carrot(self, p: np.ndarray, visible: Visible | None) -> np.ndarray:
        target = min(self.s[self.k] + self.lookahead, self.s[-1])
        over = np.flatnonzero(self.turning[self.k :] - self.turning[self.k] > self.turn_limit)
        if len(over) and self.s[self.k + over[0] - 1] < target:
            target = float(self.s[self.k + over[0] - 1])  # no farther than the turn limit
        end = np.array([np.interp(target, self.s, self.path[:, 0]),
                        np.interp(target, self.s, self.path[:, 1])])  # fmt: skip
        if visible is None:
            return end
        # candidates from the lookahead point back to the projection, every ~10 cm
        hi = int(np.searchsorted(self.s, target, side="right"))
        cand = np.vstack([end[None], self.path[self.k : hi][::-1]])
        step = max(1, len(cand) // 16)
        cand = cand[::step]
        ok = visible(p, cand)
        return cand[int(np.argmax(ok))].copy() if ok.any() else cand[-1].copy()


def turning_radius(actions: np.ndarray) -> float:
    """The radius v / |w| of the sharpest forward turn in a (K, 2) table of (v, w) actions;
    inf if no action both drives forward and turns (nothing but straight lines and
    turns in place)."""
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
    arcs = (a[:, 0] > 0.0) & (a[:, 1] != 0.0)
    return float(np.min(a[arcs, 0] / np.abs(a[arcs, 1]))) if arcs.any() else math.inf


def inside_turning_circle(x: float, y: float, radius: float) -> bool:
    """Whether the point (x, y) in the robot's frame (x ahead, y to the left) lies inside
    one of the two circles of the sharpest forward turn (``radius``, centred at (0, +-radius)).

    No forward arc of radius ``radius`` or more reaches such a point without first
    driving away from it: a robot that cannot turn in place circles it (the orbit of a
    goal beside it).
    """
    return x * x + (abs(y) - radius) ** 2 < radius * radius


def keep_rotating(
    rotating: bool,
    new_path: bool,
    ahead: float,
    side: float,
    bearing: float,
    *,
    threshold: float,
    inside_turn: bool,
    radius: float,
    until: float,
) -> bool:
    """The rotation shim after one decision, for both path followers (the simulator's
    planner, ``PlannerConfig.rotate_*``, and the robot bridge): whether the robot is to
    turn in place toward the carrot at (``ahead``, ``side``) in its frame, at ``bearing``.

    The turn starts on a new path whose carrot bears more than ``threshold`` (0: never),
    or with ``inside_turn`` while the carrot lies inside a circle of the sharpest forward
    turn (``radius``); it lasts, ``rotating`` carried from the last decision, until the
    carrot bears within ``until``.
    """
    if threshold > 0.0 and new_path and abs(bearing) > threshold:
        rotating = True
    if inside_turn and not rotating:
        rotating = inside_turning_circle(ahead, side, radius)
    return rotating and abs(bearing) > until


def densify(points: np.ndarray, step: float = PATH_STEP) -> np.ndarray:
    """``points`` (M, 2) with repeated points dropped and every segment longer than ``step``
    cut into equal pieces no longer than it (the corners kept), so projecting onto the
    nearest vertex is projecting onto the path within ``step / 2``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return p.copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    p, seg = p[keep], np.hypot(*np.diff(p[keep], axis=0).T)
    if len(p) < 2:
        return p.copy()
    out = [p[:1]]
    for a, b, length in zip(p[:-1], p[1:], seg, strict=True):
        k = max(1, math.ceil(length / step - 1e-9))
        f = np.arange(1, k + 1)[:, None] / k
        out.append(a + f * (b - a))
    return np.vstack(out)
