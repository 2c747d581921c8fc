"""N robots in N worlds, stepped together by one kernel.

:class:`BatchSim` owns the state arrays (poses, world slots, scans) and knows
nothing of goals or rewards: those belong to the tasks in ``daac.envs``.
"""

from __future__ import annotations

from collections.abc import Callable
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
        free, gmeta = K.grid_arrays(grid)
        self.body = K.BodyParams(
            action_table=np.ascontiguousarray(robot.action_array, dtype=np.float64),
            dt=float(robot.dt),
            radius=float(robot.radius),
        )
        self._lidar_params = K.LidarParams(
            beams=K.beam_table(self.angles),
            range_min=float(lidar.range_min),
            range_max=float(lidar.range_max),
            noise_std=float(lidar.noise_std),
            noise_table=np.zeros(1),
        )
        self._slots = K.WorldSlots(
            segs=np.zeros((num, seg_capacity, 4)),
            nseg=np.zeros(num, dtype=np.int64),
            circs=np.zeros((num, circ_capacity, 3)),
            ncirc=np.zeros(num, dtype=np.int64),
            use_grid=np.zeros(num, dtype=np.bool_),
            free=free,
            gmeta=gmeta,
        )
        self.state = K.RobotState(
            pose=np.zeros((num, 3)),
            scan=np.full((num, lidar.beams), lidar.range_max),
            true_scan=np.full((num, lidar.beams), lidar.range_max),
            clearance=np.full(num, lidar.range_max),
            collided=np.zeros(num, dtype=np.bool_),
            min_range=np.full(num, lidar.range_max),
        )
        self._refresh_kernel_args()
        self._worlds: list[World | None] = [None] * num
        self._rebuild: list[Callable[[np.ndarray, np.ndarray], World] | None] = [None] * num
        self.parallel = False  # use numba's threads for batches >= kernels.PARALLEL_MIN
        self._off1 = np.zeros(1, dtype=np.int64)
        self._zero_off = np.zeros(num, dtype=np.int64)

    # -- the kernel structures and named views of them (the arrays, not copies) -----
    @property
    def slots(self) -> K.WorldSlots:
        """The world slots the kernels read (replaced when a slot has to grow)."""
        return self._slots

    @property
    def lidar_params(self) -> K.LidarParams:
        """The lidar as the kernels read it (replaced when the noise table is redrawn)."""
        return self._lidar_params

    def _refresh_kernel_args(self) -> None:
        # the plain tuples entry kernels take (see daac.sim.kernels.state), packed once
        # here instead of on every step: ~1.5 us of a ~12 us single-env step
        self.kernel_args = (
            tuple(self.body),
            tuple(self.state),
            tuple(self._slots),
            tuple(self._lidar_params),
        )

    @property
    def pose(self) -> np.ndarray:
        """(num, 3) x, y (m), yaw (rad) of every robot."""
        return self.state.pose

    @property
    def scan(self) -> np.ndarray:
        """(num, beams) noisy, clipped ranges (what a policy sees), metres."""
        return self.state.scan

    @property
    def true_scan(self) -> np.ndarray:
        """(num, beams) exact ranges, metres."""
        return self.state.true_scan

    @property
    def clearance(self) -> np.ndarray:
        """(num,) gap between each robot's disc and the nearest obstacle, metres."""
        return self.state.clearance

    @property
    def collided(self) -> np.ndarray:
        """(num,) True where the disc touches an obstacle."""
        return self.state.collided

    @property
    def min_range(self) -> np.ndarray:
        """(num,) the smallest range of each robot's ``scan``, metres."""
        return self.state.min_range

    @property
    def segs(self) -> np.ndarray:
        return self.slots.segs

    @property
    def nseg(self) -> np.ndarray:
        return self.slots.nseg

    @property
    def circs(self) -> np.ndarray:
        return self.slots.circs

    @property
    def ncirc(self) -> np.ndarray:
        return self.slots.ncirc

    @property
    def use_grid(self) -> np.ndarray:
        return self.slots.use_grid

    @property
    def beams(self) -> np.ndarray:
        """The beam table: rows angle, cos, sin (robot frame)."""
        return self.lidar_params.beams

    @property
    def action_table(self) -> np.ndarray:
        """(actions, 2) rows v (m/s), w (rad/s)."""
        return self.body.action_table

    @property
    def noise_table(self) -> np.ndarray:
        return self.lidar_params.noise_table

    # -- worlds -----------------------------------------------------------------
    def reserve(self, segments: int, circles: int) -> None:
        """Grow every slot to hold at least this many segments and circles."""
        if segments > self.segs.shape[1]:
            new = np.zeros((self.num, max(segments, 2 * self.segs.shape[1]), 4))
            new[:, : self.segs.shape[1]] = self.segs
            self._slots = self._slots._replace(segs=new)
        if circles > self.circs.shape[1]:
            new = np.zeros((self.num, max(circles, 2 * self.circs.shape[1]), 3))
            new[:, : self.circs.shape[1]] = self.circs
            self._slots = self._slots._replace(circs=new)
        self._refresh_kernel_args()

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
        self._rebuild[i] = None

    def mark_world_changed(
        self, idx: np.ndarray, rebuild: Callable[[np.ndarray, np.ndarray], World] | None = None
    ) -> None:
        """Forget the cached World of slots a kernel rewrote in place.

        ``rebuild(segments, circles)`` turns a slot's arrays back into the World
        they came from (e.g. boxes and walls as shapes and bounds); without it
        :meth:`world` returns the bare edges (``World.from_arrays``).
        """
        for i in np.atleast_1d(idx):
            self._worlds[int(i)] = None
            self._rebuild[int(i)] = rebuild

    def world(self, i: int) -> World:
        """The world in slot ``i`` (rebuilt from the slot arrays if a kernel wrote it)."""
        w = self._worlds[i]
        if w is None:
            segs, circs = self.segs[i, : self.nseg[i]], self.circs[i, : self.ncirc[i]]
            rebuild = self._rebuild[i]
            if rebuild is not None:
                w = rebuild(segs, circs)
            else:
                w = World.from_arrays(segs, circs, self.grid if self.use_grid[i] else None)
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
            table = rng.standard_normal(NOISE_TABLE_SIZE + self.lidar.beams)
            self._lidar_params = self._lidar_params._replace(noise_table=table)
            self._refresh_kernel_args()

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
        threaded = self.parallel and len(idx) >= K.PARALLEL_MIN
        fn = K.observe_parallel if threaded else K.observe_serial
        fn(idx, off, *self.kernel_args)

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
        fn(acts, act, off, *self.kernel_args)
