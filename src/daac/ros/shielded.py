"""The safety shield (:mod:`daac.safety`) as the bridge's action filter, for the ROS nodes.

The shield is built from what the exported folder states
(:func:`daac.safety.navigator.navigator_shield`: the action table, dt, the robot
radius and the lidar layout the Avoidance network reads). It sees only the
bridge's scan on that layout (no map, no pose) and ranks the allowed actions by
the navigator's fused Q. With ``actions`` (the nodes' ``shield_actions``
parameter, e.g. ``spin-stop``) it may also stop and rotate in place (recovery,
docs/shield.md); give the bridge the same table (:func:`shield_table`) so it
turns those indices into velocities.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daac.bridge.core import ActionFilter
from daac.errors import DaacInputError
from daac.runtime.navigator import Decision, Navigator
from daac.safety import ShieldConfig
from daac.safety.navigator import (
    ShieldActions,
    navigator_shield,
    recovery_decide,
    recovery_rank,
)

__all__ = ["bridge_shield", "navigator_shield", "shield_filter", "shield_table"]


def shield_filter(
    nav: Navigator, config: ShieldConfig | None = None, actions: ShieldActions = None
) -> ActionFilter:
    """``NavBridge(shield=...)``: the shield's action for one scan and one decision.

    One robot: the shield keeps its tier-2 plan (``Shield.decide_one``) and, with
    recovery actions, its held turn between calls.
    """
    shield = navigator_shield(nav, config, actions)
    rec = recovery_rank(nav, shield)

    def run(scan: np.ndarray, d: Decision) -> int:
        sc = np.asarray(scan, dtype=np.float64)
        return recovery_decide(shield, rec, sc, int(d.action[0]), d.q[0])

    return run


def shield_table(nav: Navigator, actions: ShieldActions = None) -> tuple[tuple[float, float], ...]:
    """The (v, w) table a :func:`shield_filter`'s action indices refer to."""
    return navigator_shield(nav, None, actions).robot.actions


def bridge_shield(nav: Navigator, on: bool, actions: str = "") -> dict[str, Any]:
    """``NavBridge`` keywords for the nodes' ``shield`` / ``shield_actions`` parameters.

    ``actions`` "" (the default): the navigator's own actions; a set name (``spin-stop``):
    recovery actions too. ``shield_actions`` without ``shield`` is refused.
    """
    if not on:
        if actions:
            raise DaacInputError(
                "shield_actions is set but shield is off", field="shield_actions",
                expected="shield: true, or no shield_actions",
            )  # fmt: skip
        return {"shield": None}
    name = actions or None
    return {"shield": shield_filter(nav, None, name), "shield_actions": shield_table(nav, name)}
