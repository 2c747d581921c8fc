"""Frozen configs of the simulated robot and lidar (units in the field docs)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from daac.errors import DaacInputError
from daac.sim import constants as C


@dataclass(frozen=True)
class RobotConfig:
    """A differential-drive disc robot with a discrete action table.

    Attributes:
        radius: body radius in metres; collision is the disc touching an obstacle.
        dt: decision period in seconds (each action is held this long).
        actions: (K, 2) table of (linear m/s, angular rad/s), Table 1 by default.
    """

    radius: float = C.ROBOT_RADIUS
    dt: float = C.DT
    actions: tuple[tuple[float, float], ...] = field(
        default_factory=lambda: tuple((float(v), float(w)) for v, w in C.ACTIONS)
    )

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise DaacInputError(f"got {self.radius}", field="robot.radius", expected="> 0 m")
        if not self.dt > 0:
            raise DaacInputError(f"got {self.dt}", field="robot.dt", expected="> 0 s")
        if len(self.actions) == 0:
            raise DaacInputError(
                "no actions", field="robot.actions", expected="at least one (v, w) pair"
            )

    @property
    def action_array(self) -> np.ndarray:
        """The action table as a (K, 2) float64 array."""
        return np.asarray(self.actions, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class LidarConfig:
    """A planar 2-D lidar at the robot centre.

    Beam ``i`` (0-based) points at ``-fov/2 + i * fov / (beams - 1)`` radians in
    the robot frame (counter-clockwise, 0 = straight ahead), the ROS
    ``LaserScan`` order: beam 0 is the rightmost, the last beam the leftmost.

    Attributes:
        beams: number of beams.
        fov: field of view in radians, centred on the heading.
        range_min: shortest reported range in metres (closer returns are clipped up).
        range_max: longest range in metres; no return reads exactly range_max.
        noise_std: standard deviation in metres of the additive Gaussian range
            noise (applied to returns, then clipped); 0 turns noise off.
    """

    beams: int = C.LIDAR_BEAMS
    fov: float = C.LIDAR_FOV
    range_min: float = C.LIDAR_RANGE_MIN
    range_max: float = C.LIDAR_RANGE_MAX
    noise_std: float = C.LIDAR_NOISE_STD

    def __post_init__(self) -> None:
        if self.beams < 1:
            raise DaacInputError(f"got {self.beams}", field="lidar.beams", expected=">= 1")
        if not 0 < self.fov <= 2 * np.pi:
            raise DaacInputError(f"got {self.fov}", field="lidar.fov", expected="in (0, 2*pi] rad")
        if not 0 <= self.range_min < self.range_max:
            raise DaacInputError(
                f"got [{self.range_min}, {self.range_max}]",
                field="lidar.range",
                expected="0 <= range_min < range_max (metres)",
            )
        if not self.noise_std >= 0:
            raise DaacInputError(
                f"got {self.noise_std}", field="lidar.noise_std", expected=">= 0 m"
            )

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the robot frame, radians, shape (beams,)."""
        if self.beams == 1:
            return np.zeros(1)
        return np.linspace(-self.fov / 2, self.fov / 2, self.beams)
