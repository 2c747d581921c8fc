"""The safety shield (:mod:`daac.safety`) as the bridge's action filter, for the ROS nodes.

The shield is built from what the exported folder states
(:func:`daac.safety.navigator.navigator_shield`: the action table, dt, the robot
radius and the lidar layout the Avoidance network reads). It sees only the
bridge's scan on that layout (no map, no pose) and ranks the allowed actions by
the navigator's fused Q. With ``actions`` (the nodes' ``shield_actions``
parameter, e.g. ``spin-stop``) it may also stop and rotate in place (recovery,
docs/shield.md); the filter carries that table, and the bridge drives by it.
"""

from __future__ import annotations

import numpy as np

from daac.errors import DaacInputError
from daac.runtime.navigator import Decision, Navigator
from daac.safety import ShieldConfig
from daac.safety.navigator import (
    ShieldActions,
    navigator_shield,
    recovery_rank,
)

__all__ = ["ShieldFilter", "bridge_shield", "navigator_shield", "shield_filter"]


class ShieldFilter:
    """``NavBridge(shield=...)``: the shield's action for one scan and one decision.

    One robot: the shield keeps its tier-2 plan (``Shield.decide_one``) and, with
    recovery actions, its held turn between calls; ``reset`` forgets both (the bridge
    calls it whenever it stops the robot). ``actions`` is the (v, w) table its indices
    refer to: the navigator's, plus the recovery actions (e.g. ``spin-stop``).
    """

    def __init__(
        self, nav: Navigator, config: ShieldConfig | None = None, actions: ShieldActions = None
    ) -> None:
        self.shield = navigator_shield(nav, config, actions)
        self.actions = self.shield.robot.actions
        self._rec = recovery_rank(nav, self.shield)

    def __call__(self, scan: np.ndarray, d: Decision) -> int:
        sc = np.asarray(scan, dtype=np.float64)
        q = d.q_g if self.shield.config.rank == "goal" else d.q
        return self.shield.decide_one(sc, int(d.action[0]), q[0], self._rec)

    def reset(self) -> None:
        self.shield.reset_one()
        if self._rec is not None:
            self._rec.reset(0)


def shield_filter(
    nav: Navigator, config: ShieldConfig | None = None, actions: ShieldActions = None
) -> ShieldFilter:
    """The shield as the bridge's action filter (:class:`ShieldFilter`)."""
    return ShieldFilter(nav, config, actions)


def bridge_shield(nav: Navigator, on: bool, actions: str = "") -> ShieldFilter | None:
    """The bridge's shield for the nodes' ``shield`` / ``shield_actions`` parameters.

    ``actions`` "" (the default): the navigator's own actions; a set name (``spin-stop``):
    recovery actions too. ``shield_actions`` without ``shield`` is refused.
    """
    if not on:
        if actions:
            raise DaacInputError(
                "shield_actions is set but shield is off", field="shield_actions",
                expected="shield: true, or no shield_actions",
            )  # fmt: skip
        return None
    return ShieldFilter(nav, None, actions or None)
