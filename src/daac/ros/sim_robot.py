"""The daac simulator as one robot driven by velocity commands (no ROS here).

What the ROS sim node (``daac.ros.sim_node``) publishes: a scenario's world,
a robot at an episode's start pose that integrates the latest ``(v, w)`` (the
exact unicycle arc, in sub-steps so a collision is caught), and its lidar as
a LaserScan-like dict. A robot that touches an obstacle stops for good
(``collided``), as an episode would end.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from daac.sim.builtin import load_scenario
from daac.sim.config import LidarConfig
from daac.sim.kernels import integrate_arc
from daac.sim.scenario import Scenario

SUBSTEP: float = 0.05  # seconds: 2 cm at 0.4 m/s, well under the robot radius


class SimRobot:
    """One simulated robot in a scenario's world.

    Args:
        scenario: built-in name, YAML path or a Scenario.
        episode: which listed episode gives the world, start pose and goals.
        seed: seeds the lidar noise (and a generated scenario's draw).
        noise_std: lidar noise override, metres (None: the scenario's).
        lidar: a different lidar than the scenario's (e.g. a 360-beam one).
    """

    def __init__(
        self,
        scenario: str | Scenario,
        episode: int = 0,
        seed: int = 0,
        noise_std: float | None = None,
        lidar: LidarConfig | None = None,
    ) -> None:
        self.scenario = load_scenario(scenario) if isinstance(scenario, str) else scenario
        self.rng = np.random.default_rng(seed)
        ep = self.scenario.episode(episode, self.rng)
        lid = lidar or self.scenario.lidar
        if noise_std is not None:
            lid = LidarConfig(lid.beams, lid.fov, lid.range_min, lid.range_max, noise_std)
        self.lidar = lid
        from daac.sim.batch import BatchSim

        self.sim = BatchSim(1, self.scenario.robot, lid, grid=self.scenario.grid)
        self.sim.set_world(0, ep.world)
        self.sim.pose[0] = ep.start
        self.sim.seed_noise(self.rng)
        self.goals: list[tuple[float, float]] = [(float(g[0]), float(g[1])) for g in ep.goals]
        self.time = 0.0
        self.path_length = 0.0
        self.min_clearance = math.inf
        self._observe()

    def _observe(self) -> None:
        self.sim.observe(np.zeros(1, dtype=np.int64), self.rng)
        self.min_clearance = min(self.min_clearance, float(self.sim.clearance[0]))

    @property
    def collided(self) -> bool:
        return bool(self.sim.collided[0])

    @property
    def pose(self) -> tuple[float, float, float]:
        x, y, yaw = self.sim.pose[0]
        return float(x), float(y), float(yaw)

    def step(self, v: float, w: float, dt: float) -> None:
        """Hold (v, w) for dt seconds (nothing moves once collided)."""
        left = float(dt)
        while left > 1e-12 and not self.collided:
            h = min(SUBSTEP, left)
            x, y, yaw = self.pose
            nx, ny, nyaw = integrate_arc(x, y, yaw, float(v), float(w), h)
            self.sim.pose[0] = (nx, ny, nyaw)
            self.path_length += math.hypot(nx - x, ny - y)
            self._observe()
            left -= h
        self.time += float(dt)

    def scan(self) -> dict[str, Any]:
        """The current scan in LaserScan fields (beam 0 rightmost, counter-clockwise)."""
        a = self.lidar.angles
        inc = float(a[1] - a[0]) if len(a) > 1 else 0.0
        return {
            "angle_min": float(a[0]),
            "angle_max": float(a[-1]),
            "angle_increment": inc,
            "range_min": float(self.lidar.range_min),
            "range_max": float(self.lidar.range_max),
            "ranges": self.sim.scan[0].astype(np.float32).tolist(),
        }
