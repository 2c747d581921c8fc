"""The named structures the kernels take, and their shared options.

Kernels see the simulator through four NamedTuples of arrays (numba compiles
them to structs in nopython mode, and caches functions that take them):

* :class:`WorldSlots`: what each robot's world is made of;
* :class:`LidarParams`: beams, range limits and the noise table;
* :class:`BodyParams`: the action table, decision period and body radius;
* :class:`RobotState`: per-robot pose, scans, clearance and collision flag.

Entry kernels (those Python calls) take each structure as a *plain* tuple in
the field order of its class (``tuple(slots)``) and name it again on their
first line (``WorldSlots(*slots)``): numba types a plain tuple of arrays in
its C dispatcher but a NamedTuple in Python, which costs ~6 us a call, a third
of the single-env step budget. Everything below the entry uses the names.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
PARALLEL_MIN = 16  # batches at least this big may use the threaded kernels
CLEARANCE_CAP = 1.0  # metres: robot clearance is exact below this, reported as this above


class WorldSlots(NamedTuple):
    """The worlds of ``N`` robots, one slot each (all geometry float64, metres).

    Slot ``i`` sees ``segs[i, :nseg[i]]`` (rows x0, y0, x1, y1), ``circs[i, :ncirc[i]]``
    (rows cx, cy, r) and, where ``use_grid[i]``, the occupancy grid every slot
    shares, given as ``free`` = ``chebyshev_free(occupied)`` (H, W uint8, 0 =
    occupied, row 0 at the lowest y) with ``gmeta`` = (resolution, ox, oy, cos
    yaw, sin yaw).
    """

    segs: np.ndarray  # (N, S, 4) float64
    nseg: np.ndarray  # (N,) int64
    circs: np.ndarray  # (N, C, 3) float64
    ncirc: np.ndarray  # (N,) int64
    use_grid: np.ndarray  # (N,) bool
    free: np.ndarray  # (H, W) uint8
    gmeta: np.ndarray  # (5,) float64


class LidarParams(NamedTuple):
    """The lidar as the kernels read it (see ``LidarConfig``).

    ``beams`` is the beam table (rows angle, cos, sin in the robot frame);
    ``noise_table`` the N(0, 1) draws a scan reads a window of (``BatchSim.seed_noise``).
    """

    beams: np.ndarray  # (3, B) float64
    range_min: float
    range_max: float
    noise_std: float
    noise_table: np.ndarray  # (T,) float64


class BodyParams(NamedTuple):
    """The robot body: ``action_table`` rows (v m/s, w rad/s), ``dt`` s, ``radius`` m."""

    action_table: np.ndarray  # (A, 2) float64
    dt: float
    radius: float


class RobotState(NamedTuple):
    """Per-robot state the kernels write.

    ``clearance`` is the gap between the robot's disc and the nearest obstacle
    (<= 0 is a collision; capped at CLEARANCE_CAP); ``collided`` is clearance <= 0.
    ``true_scan`` holds the exact ranges, ``scan`` the noisy, clipped ones and
    ``min_range`` the smallest of those (written with the scan: a numpy ``min``
    per info dict cost ~1 us of the single-env step).
    """

    pose: np.ndarray  # (N, 3) float64: x, y, yaw
    scan: np.ndarray  # (N, B) float64
    true_scan: np.ndarray  # (N, B) float64
    clearance: np.ndarray  # (N,) float64
    collided: np.ndarray  # (N,) bool
    min_range: np.ndarray  # (N,) float64: min over the robot's ``scan``
