"""World queries from Python: clearance of points and exact scans of a :class:`World`.

These pack one world into the kernels' structures (see ``state``); they are
the reference paths tests and world generators use, not the stepping loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np

from daac.errors import DaacInputError
from daac.sim.kernels.geometry import chebyshev_free, clearance_at
from daac.sim.kernels.state import (
    JIT,
    PARALLEL_MIN,
    BodyParams,
    LidarParams,
    RobotState,
    WorldSlots,
)
from daac.sim.kernels.step import observe_parallel, observe_serial

if TYPE_CHECKING:
    from daac.sim.occupancy import OccupancyGrid
    from daac.sim.world import World

EMPTY_GRID = np.full((1, 1), 255, dtype=np.uint8)
EMPTY_GMETA = np.array([1.0, 0.0, 0.0, 1.0, 0.0])


@nb.njit(**JIT)
def _clearance_points(points, world_t, reach, out) -> None:
    world = WorldSlots(*world_t)
    for j in range(points.shape[0]):
        out[j] = clearance_at(points[j, 0], points[j, 1], world, 0, reach)


def grid_arrays(grid: OccupancyGrid | None) -> tuple[np.ndarray, np.ndarray]:
    """(chebyshev_free, gmeta) of an OccupancyGrid, computed once per grid object."""
    if grid is None:
        return EMPTY_GRID, EMPTY_GMETA
    cached = grid.__dict__.get("_kernel_free")
    if cached is None:
        occ, gmeta = grid.kernel_arrays()
        cached = (chebyshev_free(occ), gmeta)
        grid.__dict__["_kernel_free"] = cached  # frozen dataclass: cache beside its fields
    return cached


def world_slots(world: World, num: int = 1) -> WorldSlots:
    """``world`` loaded into ``num`` identical slots."""
    free, gmeta = grid_arrays(world.grid)
    segs = np.ascontiguousarray(world.segments, dtype=np.float64).reshape(-1, 4)
    circs = np.ascontiguousarray(world.circles, dtype=np.float64).reshape(-1, 3)
    return WorldSlots(
        segs=np.ascontiguousarray(np.broadcast_to(segs, (num, *segs.shape))),
        nseg=np.full(num, len(segs), dtype=np.int64),
        circs=np.ascontiguousarray(np.broadcast_to(circs, (num, *circs.shape))),
        ncirc=np.full(num, len(circs), dtype=np.int64),
        use_grid=np.full(num, world.grid is not None),
        free=free,
        gmeta=gmeta,
    )


def clearance_batch(points: np.ndarray, world: World, reach: float = np.inf) -> np.ndarray:
    """Distance from each point (M, 2) to the nearest obstacle surface of ``world``."""
    out = np.empty(len(points))
    _clearance_points(
        np.ascontiguousarray(points, dtype=np.float64),
        tuple(world_slots(world)),
        min(reach, 1e9),
        out,
    )
    return out


def beam_table(angles: Any) -> np.ndarray:
    """Rows angle, cos, sin of beam angles (robot frame): the ``beams`` kernels take."""
    a = np.asarray(angles, dtype=np.float64)
    return np.ascontiguousarray(np.stack([a, np.cos(a), np.sin(a)]))


ANGLE_TOL = 1e-9
"""Radians by which the gaps between sorted beam angles may differ (float rounding)."""


def kernel_angles(angles: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """Beam angles in the form the ray-cast kernel needs, from any order and offset.

    The kernel (``raycast.cast_scan``) finds the beams a shape can hit from the first
    angle and the spacing alone, so it needs evenly spaced, increasing angles inside
    [-pi, pi]. Returns (those angles, ``order``: the kernel's column of each given beam,
    ``turn``: radians to add to each pose's yaw so they point where the given ones do).

    Raises:
        DaacInputError: angles that are not finite, not 1-D, not evenly spaced once
            sorted, or that span more than one turn.
    """
    a = np.asarray(angles, dtype=np.float64)
    expected = "a 1-D array of evenly spaced beam angles in radians (any order), one turn at most"
    if a.ndim != 1 or a.size == 0 or not np.isfinite(a).all():
        raise DaacInputError(f"got shape {a.shape}", field="angles", expected=expected)
    order = np.argsort(a, kind="stable")
    s = a[order]
    if a.size > 1:
        inc = (s[-1] - s[0]) / (a.size - 1)
        gaps = np.diff(s)
        if inc <= 0.0 or np.abs(gaps - inc).max() > ANGLE_TOL:
            worst = int(np.argmax(np.abs(gaps - inc)))
            raise DaacInputError(
                f"the sorted angles are not evenly spaced: gap {gaps[worst]:.6g} rad after"
                f" {s[worst]:.6g} rad, mean gap {inc:.6g} rad",
                field="angles",
                expected=expected,
            )
        if s[-1] - s[0] > 2 * np.pi + ANGLE_TOL:
            raise DaacInputError(
                f"the angles span {s[-1] - s[0]:.6g} rad", field="angles", expected=expected
            )
    turn = 0.0
    if s[0] < -np.pi or s[-1] > np.pi:  # e.g. a rear lidar: centre it, turn the poses
        turn = float((s[0] + s[-1]) / 2)
        s = s - turn
    return np.ascontiguousarray(s), np.argsort(order), turn


def scan_world(world: World, poses: np.ndarray, angles: Any, range_max: float) -> np.ndarray:
    """Exact noiseless scans (M, beams) of ``world`` from poses (M, 3): the reference path.

    ``angles`` (robot frame, radians) must be evenly spaced once sorted and span one turn
    at most; any order and any multiple of 2*pi are fine (``kernel_angles``). Column j of
    the result is the range of ``angles[j]``.

    Raises:
        DaacInputError: bad ``angles`` (named, with what was expected) or poses not (M, 3).
    """
    poses = np.array(np.atleast_2d(poses), dtype=np.float64, order="C")
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise DaacInputError(f"got shape {poses.shape}", field="poses", expected="(M, 3) x, y, yaw")
    angles, column, turn = kernel_angles(angles)
    if turn:
        poses[:, 2] += turn
    m = len(poses)
    nbeams = len(angles)
    robot = RobotState(
        pose=poses,
        scan=np.empty((m, nbeams)),
        true_scan=np.empty((m, nbeams)),
        clearance=np.empty(m),
        collided=np.empty(m, dtype=np.bool_),
        min_range=np.empty(m),
    )
    lidar = LidarParams(
        beams=beam_table(angles),
        range_min=0.0,
        range_max=float(range_max),
        noise_std=0.0,
        noise_table=np.zeros(1),
    )
    fn = observe_parallel if m >= PARALLEL_MIN else observe_serial
    fn(
        np.arange(m),
        np.zeros(m, dtype=np.int64),
        tuple(BodyParams(np.zeros((1, 2)), 0.0, 0.0)),
        tuple(robot),
        tuple(world_slots(world, m)),
        tuple(lidar),
    )
    return robot.true_scan[:, column]
