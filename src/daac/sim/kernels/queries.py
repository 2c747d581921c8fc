"""World queries from Python: clearance of points and exact scans of a :class:`World`.

These pack one world into the kernels' structures (see ``state``); they are
the reference paths tests and world generators use, not the stepping loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np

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


def scan_world(world: World, poses: np.ndarray, angles: Any, range_max: float) -> np.ndarray:
    """Exact noiseless scans (M, beams) of ``world`` from poses (M, 3): the reference path."""
    poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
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
    return robot.true_scan
