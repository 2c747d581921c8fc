"""N robots in N worlds, stepped together by one kernel.

:class:`BatchSim` owns the state arrays (poses, world slots, scans) and knows
nothing of goals or rewards: those belong to the tasks in ``daac.envs``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from daac.sim import kernels as K
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.world import World

if TYPE_CHECKING:
    from daac.sim.occupancy import OccupancyGrid

NOISE_TABLE_SIZE = 1 << 18  # N(0, 1) draws per robot batch (2 MiB); see BatchSim.seed_noise


class BatchSim:
    """Kinematics, collision and lidar for ``num`` robots, each in its own world slot.

    Args:
        num: number of robots (and world slots).
        robot: body radius, decision period and action table.
        lidar: beams, field of view, range limits and noise.
        grid: one occupancy grid shared by every slot that uses it, or None.
        seg_capacity / circ_capacity: initial slot sizes; they grow on demand.
    """

    def __init__(
        self,
        num: int,
        robot: RobotConfig,
        lidar: LidarConfig,
        grid: OccupancyGrid | None = None,
        seg_capacity: int = 32,
        circ_capacity: int = 16,
    ) -> None:
        if num < 1:
            raise ValueError(f"num must be >= 1, got {num}")
        self.num = num
        self.robot = robot
        self.lidar = lidar
        self.grid = grid
        self.angles = lidar.angles.astype(np.float64)
        self.beams = K.beam_table(self.angles)
        self.action_table = np.ascontiguousarray(robot.action_array)
        self._occ, self._gmeta = K.grid_arrays(grid)
        self.pose = np.zeros((num, 3))
        self.segs = np.zeros((num, seg_capacity, 4))
        self.nseg = np.zeros(num, dtype=np.int64)
        self.circs = np.zeros((num, circ_capacity, 3))
        self.ncirc = np.zeros(num, dtype=np.int64)
        self.use_grid = np.zeros(num, dtype=np.bool_)
        self.scan = np.full((num, lidar.beams), lidar.range_max)
        self.true_scan = np.full((num, lidar.beams), lidar.range_max)
        self.collided = np.zeros(num, dtype=np.bool_)
        self.clearance = np.full(num, lidar.range_max)
        self._worlds: list[World | None] = [None] * num
        self.parallel = False  # use numba's threads for batches >= kernels.PARALLEL_MIN
        self.noise_table = np.zeros(1)
        self._off1 = np.zeros(1, dtype=np.int64)
        self._zero_off = np.zeros(num, dtype=np.int64)

    # -- worlds -----------------------------------------------------------------
    def reserve(self, segments: int, circles: int) -> None:
        """Grow every slot to hold at least this many segments and circles."""
        if segments > self.segs.shape[1]:
            new = np.zeros((self.num, max(segments, 2 * self.segs.shape[1]), 4))
            new[:, : self.segs.shape[1]] = self.segs
            self.segs = new
        if circles > self.circs.shape[1]:
            new = np.zeros((self.num, max(circles, 2 * self.circs.shape[1]), 3))
            new[:, : self.circs.shape[1]] = self.circs
            self.circs = new

    def set_world(self, i: int, world: World) -> None:
        """Load ``world`` into slot ``i`` (a no-op if it is already there)."""
        if self._worlds[i] is world:
            return
        if world.grid is not None and world.grid is not self.grid:
            raise ValueError(
                "a world's occupancy grid must be the one this BatchSim was built with"
            )
        s, c = world.segments, world.circles
        self.reserve(len(s), len(c))
        self.segs[i, : len(s)] = s
        self.nseg[i] = len(s)
        self.circs[i, : len(c)] = c
        self.ncirc[i] = len(c)
        self.use_grid[i] = world.grid is not None
        self._worlds[i] = world

    def mark_world_changed(self, idx: np.ndarray) -> None:
        """Forget the cached World of slots a kernel rewrote in place."""
        for i in np.atleast_1d(idx):
            self._worlds[int(i)] = None

    def world(self, i: int) -> World:
        """The world in slot ``i`` (rebuilt from the slot arrays if a kernel wrote it)."""
        w = self._worlds[i]
        if w is None:
            w = World.from_arrays(
                self.segs[i, : self.nseg[i]],
                self.circs[i, : self.ncirc[i]],
                self.grid if self.use_grid[i] else None,
            )
            self._worlds[i] = w
        return w

    # -- stepping -----------------------------------------------------------------
    def seed_noise(self, rng: np.random.Generator) -> None:
        """Draw the table of N(0, 1) values the lidar noise is read from.

        Drawing 108 fresh normals per robot per step costs more than the whole
        ray cast, so, as in the shared noise table of Salimans et al. (2017),
        each scan reads a window of this table at an offset drawn from ``rng``
        every step. Call it on every seeded reset so a seed fixes the trajectory.
        """
        if self.lidar.noise_std > 0.0:
            self.noise_table = rng.standard_normal(NOISE_TABLE_SIZE + self.lidar.beams)

    def noise_offsets(self, n: int, rng: np.random.Generator | None) -> np.ndarray:
        """Per-robot window offsets into the noise table for one step (zeros if noise is off)."""
        if self.lidar.noise_std > 0.0:
            if rng is None:
                raise ValueError("lidar noise is on: pass the episode's numpy Generator as rng")
            if len(self.noise_table) < NOISE_TABLE_SIZE:
                self.seed_noise(rng)
            if n == 1:
                self._off1[0] = int(rng.random() * NOISE_TABLE_SIZE)
                return self._off1
            return (rng.random(n) * NOISE_TABLE_SIZE).astype(np.int64)
        return self._zero_off[:n]

    def observe(self, idx: np.ndarray, rng: np.random.Generator | None) -> None:
        """Re-scan the slots in ``idx`` at their current poses (after a reset)."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        if len(idx) == 0:
            return
        off = self.noise_offsets(len(idx), rng)
        fn = (
            K.observe_parallel
            if self.parallel and len(idx) >= K.PARALLEL_MIN
            else (K.observe_serial)
        )
        fn(
            idx,
            self.pose,
            self.beams,
            self.segs,
            self.nseg,
            self.circs,
            self.ncirc,
            self.use_grid,
            self._occ,
            self._gmeta,
            self.lidar.range_max,
            self.lidar.range_min,
            self.lidar.noise_std,
            self.noise_table,
            off,
            self.scan,
            self.true_scan,
            self.robot.radius,
            self.clearance,
            self.collided,
        )

    def step(
        self, actions: np.ndarray, rng: np.random.Generator | None, active: np.ndarray | None = None
    ) -> None:
        """Hold each robot's action for one period; update pose, collision and scan in place."""
        acts = np.asarray(actions)
        if acts.shape != (self.num,) or acts.dtype.kind not in "iu":
            raise ValueError(f"actions must be {self.num} integers, got {actions!r}")
        if acts.min() < 0 or acts.max() >= len(self.action_table):
            raise ValueError(f"actions must be in [0, {len(self.action_table)}), got {acts}")
        acts = acts.astype(np.int64, copy=False)
        act = np.ones(self.num, dtype=np.bool_) if active is None else active
        off = self.noise_offsets(self.num, rng)
        fn = K.step_parallel if self.parallel and self.num >= K.PARALLEL_MIN else K.step_serial
        fn(
            acts,
            self.action_table,
            self.robot.dt,
            self.robot.radius,
            self.pose,
            act,
            self.segs,
            self.nseg,
            self.circs,
            self.ncirc,
            self.use_grid,
            self._occ,
            self._gmeta,
            self.beams,
            self.lidar.range_max,
            self.lidar.range_min,
            self.lidar.noise_std,
            self.noise_table,
            off,
            self.scan,
            self.true_scan,
            self.collided,
            self.clearance,
        )
