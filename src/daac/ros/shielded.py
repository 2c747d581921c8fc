"""The safety shield (:mod:`daac.safety`) as the bridge's action filter, for the ROS nodes.

The shield is built from what the exported folder states
(:func:`daac.safety.navigator.navigator_shield`: the action table, dt, the robot
radius and the lidar layout the Avoidance network reads). It sees only the
bridge's scan on that layout (no map, no pose) and ranks the allowed actions by
the navigator's fused Q.
"""

from __future__ import annotations

import numpy as np

from daac.bridge.core import ActionFilter
from daac.runtime.navigator import Decision, Navigator
from daac.safety import ShieldConfig
from daac.safety.navigator import navigator_shield

__all__ = ["navigator_shield", "shield_filter"]


def shield_filter(nav: Navigator, config: ShieldConfig | None = None) -> ActionFilter:
    """``NavBridge(shield=...)``: the shield's action for one scan and one decision.

    One robot: the shield keeps its tier-2 plan between calls (``Shield.decide_one``).
    """
    shield = navigator_shield(nav, config)

    def run(scan: np.ndarray, d: Decision) -> int:
        return shield.decide_one(np.asarray(scan, dtype=np.float64), int(d.action[0]), d.q[0])

    return run
