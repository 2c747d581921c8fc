"""The safety shield (:mod:`daac.safety`) as the bridge's action filter, for the ROS nodes.

The shield is built from what the exported folder states: the action table, dt,
the robot radius and the lidar layout the Avoidance network reads. It sees only
the bridge's scan on that layout (no map, no pose) and ranks the allowed actions
by the navigator's fused Q.
"""

from __future__ import annotations

import numpy as np

from daac.bridge.core import ActionFilter
from daac.errors import DaacInputError
from daac.runtime.navigator import Decision, Navigator
from daac.safety import Shield, ShieldConfig
from daac.sim import constants as C
from daac.sim.config import LidarConfig, RobotConfig


def navigator_shield(nav: Navigator, config: ShieldConfig | None = None) -> Shield:
    """A Shield for the robot and lidar layout of an exported navigator."""
    lay = nav.lidar
    lidar = LidarConfig(
        beams=lay.beams,
        fov=lay.angle_max - lay.angle_min,
        range_min=lay.range_min,
        range_max=lay.range_max,
        noise_std=0.0,
    )
    if not np.allclose(lidar.angles, lay.angles, atol=1e-9):
        raise DaacInputError(
            "the shield needs a lidar layout centred on the heading",
            field="lidar.angle_min",
            expected=f"angle_min = -angle_max (got {lay.angle_min:g}, {lay.angle_max:g})",
        )
    robot = RobotConfig(
        radius=float(nav.task.get("robot_radius", C.ROBOT_RADIUS)),
        dt=nav.dt,
        actions=tuple((float(v), float(w)) for v, w in nav.actions),
    )
    return Shield(robot, lidar, config)


def shield_filter(nav: Navigator, config: ShieldConfig | None = None) -> ActionFilter:
    """``NavBridge(shield=...)``: the shield's action for one scan and one decision."""
    shield = navigator_shield(nav, config)

    def run(scan: np.ndarray, d: Decision) -> int:
        return int(shield.decide(scan[None], d.action, d.q).action[0])

    return run
