"""The batched sim kernels: sense robots where they stand, or move them one step.

Each batched kernel exists twice around one per-robot function: a serial loop
for small batches (no thread start-up cost) and a ``parallel=True`` one. (Two
distinct Python functions, so numba's on-disk cache keeps both.) The batched
kernels are entries: they take the structures of ``state`` as plain tuples
(``*_t`` arguments) and name them on their first lines (see
``daac.sim.kernels.state``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from daac.sim.kernels.geometry import clearance_at
from daac.sim.kernels.motion import integrate_arc
from daac.sim.kernels.raycast import add_noise, cast_scan
from daac.sim.kernels.state import (
    CLEARANCE_CAP,
    JIT,
    BodyParams,
    LidarParams,
    RobotState,
    WorldSlots,
)


@nb.njit(**JIT)
def observe_one(
    i: int, robot: RobotState, world: WorldSlots, lidar: LidarParams, radius: float, off: int
) -> None:
    """Sense robot ``i`` where it stands: exact ranges into ``true_scan``, noisy and
    clipped ones into ``scan``, its disc clearance and collision flag."""
    x = robot.pose[i, 0]
    y = robot.pose[i, 1]
    c = clearance_at(x, y, world, i, CLEARANCE_CAP + radius)
    robot.clearance[i] = c - radius
    robot.collided[i] = c <= radius
    cast_scan(x, y, robot.pose[i, 2], lidar, world, i, robot.true_scan[i])
    add_noise(i, robot, lidar, off)


@nb.njit(**JIT)
def observe_serial(idx, noise_off, body_t, robot_t, world_t, lidar_t) -> None:
    """Sense the robots in ``idx`` in turn (``noise_off[j]`` is robot ``idx[j]``'s)."""
    radius = BodyParams(*body_t).radius
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    for j in range(idx.shape[0]):
        observe_one(idx[j], robot, world, lidar, radius, noise_off[j])


@nb.njit(parallel=True, **JIT)
def observe_parallel(idx, noise_off, body_t, robot_t, world_t, lidar_t) -> None:
    """``observe_serial`` over numba's threads."""
    radius = BodyParams(*body_t).radius
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    for j in nb.prange(idx.shape[0]):
        observe_one(idx[j], robot, world, lidar, radius, noise_off[j])


@nb.njit(**JIT)
def move_and_sense(
    i: int,
    a: int,
    body: BodyParams,
    robot: RobotState,
    world: WorldSlots,
    lidar: LidarParams,
    off: int,
) -> float:
    """One robot, one decision step: arc-integrate action ``a``, re-scan, and return the
    clearance between its disc and the nearest obstacle (<= 0 is a collision; capped
    at CLEARANCE_CAP). Writes the pose and scans; the caller stores the clearance."""
    pose = robot.pose
    v = body.action_table[a, 0]
    w = body.action_table[a, 1]
    nx, ny, nyaw = integrate_arc(pose[i, 0], pose[i, 1], pose[i, 2], v, w, body.dt)
    pose[i, 0] = nx
    pose[i, 1] = ny
    pose[i, 2] = nyaw
    c = clearance_at(nx, ny, world, i, CLEARANCE_CAP + body.radius)
    cast_scan(nx, ny, nyaw, lidar, world, i, robot.true_scan[i])
    add_noise(i, robot, lidar, off)
    return c - body.radius


@nb.njit(**JIT)
def _step_one(
    i: int,
    actions: np.ndarray,
    active: np.ndarray,
    noise_off: np.ndarray,
    body: BodyParams,
    robot: RobotState,
    world: WorldSlots,
    lidar: LidarParams,
) -> None:
    if active[i]:
        c = move_and_sense(i, actions[i], body, robot, world, lidar, noise_off[i])
        robot.clearance[i] = c
        robot.collided[i] = c <= 0.0


@nb.njit(**JIT)
def step_serial(actions, active, noise_off, body_t, robot_t, world_t, lidar_t) -> None:
    """Move every active robot one decision step, check collision, re-scan.

    ``robot.clearance`` receives the distance from the robot's surface to the nearest
    obstacle (negative = overlap; capped at CLEARANCE_CAP); ``collided`` is clearance <= 0.
    """
    body = BodyParams(*body_t)
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    for i in range(robot.pose.shape[0]):
        _step_one(i, actions, active, noise_off, body, robot, world, lidar)


@nb.njit(parallel=True, **JIT)
def step_parallel(actions, active, noise_off, body_t, robot_t, world_t, lidar_t) -> None:
    """``step_serial`` over numba's threads."""
    body = BodyParams(*body_t)
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    for i in nb.prange(robot.pose.shape[0]):
        _step_one(i, actions, active, noise_off, body, robot, world, lidar)
