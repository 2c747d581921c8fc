"""Follow a planned path with a lookahead point (pure pursuit's carrot).

:class:`PathFollower` lives in :mod:`daac.runtime.path` (numpy only), which the
robot bridge shares; this module adds what only the simulator's planner needs.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from daac.runtime.path import PathFollower, Visible

__all__ = ["PathFollower", "Visible", "poses_to_path"]


def poses_to_path(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 2) and accumulated driven turning (M,) of a kinematic path of poses (N, 3).

    Turns in place (the point does not move) add no driven turning and
    collapse into one point.
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    pts, turn = [p[0, :2]], [0.0]
    for a, b in itertools.pairwise(p):
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:
            continue
        d = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
        pts.append(b[:2])
        turn.append(turn[-1] + abs(d))
    return np.asarray(pts), np.asarray(turn)
