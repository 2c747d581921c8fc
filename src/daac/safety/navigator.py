"""The shield in front of the torch-free runtime: an exported navigator whose actions are checked.

``daac export`` writes what the shield needs (the action table, dt, the robot
radius and the lidar layout the Avoidance network reads), so a robot's
computer builds the same shield ``daac eval --shield`` uses from the folder
alone: numpy + numba, no torch. The navigator proposes, the shield lets the
action run or replaces it, ranking the allowed actions by the navigator's fused
Q (eq. 14), or its Goal network's Q with ``ShieldConfig.rank = "goal"``. The ROS
nodes' ``shield`` parameter (``daac.ros.shielded``) and
``benchmarks/shield_speed.py`` go through here.

Imports: ``daac.runtime`` (tier 3) and this package only, so the runtime itself
stays free of numba and the layers stay one-way.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from daac.errors import DaacInputError
from daac.runtime.navigator import Decision, Navigator, table_velocity
from daac.safety.recovery import RecoveryRank, check_extends
from daac.safety.shield import Shield, ShieldConfig
from daac.sim import constants as C
from daac.sim.action_sets import action_table
from daac.sim.config import LidarConfig, RobotConfig

ShieldActions = str | Sequence[Sequence[float]] | None


def navigator_shield(
    nav: Navigator, config: ShieldConfig | None = None, actions: ShieldActions = None
) -> Shield:
    """A Shield for the robot and lidar layout of an exported navigator.

    ``actions``: an action set (name or (v, w) table) extending the navigator's, whose
    extra actions only the shield runs (recovery: stop, rotate in place); None: the
    navigator's own.
    """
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
    own = tuple((float(v), float(w)) for v, w in nav.actions)
    table = own if actions is None else action_table(actions, field="shield_actions")
    check_extends(np.asarray(own), np.asarray(table), "shield_actions")
    robot = RobotConfig(
        radius=float(nav.task.get("robot_radius", C.ROBOT_RADIUS)), dt=nav.dt, actions=table
    )
    return Shield(robot, lidar, config)


def recovery_rank(nav: Navigator, shield: Shield) -> RecoveryRank | None:
    """The ranking of the shield's extra actions, if its table extends the navigator's."""
    n = len(nav.actions)
    return shield.recovery(n) if len(shield.actions) > n else None


class ShieldedNavigator:
    """A :class:`~daac.runtime.Navigator` with every action checked by the shield.

    ``act`` (one robot) and ``act_batch`` / ``decide`` (N robots) mirror the
    navigator's. The shield's tier-2 plan (the rest of the escape it last
    certified, :class:`~daac.safety.shield.Shield`) is kept between calls, one
    for ``act`` and one per row for the batch: call :meth:`reset` when a robot
    starts anew (placed by hand, a new episode).

    ``actions`` (e.g. ``"spin-stop"`` for a Table 1 export): the shield may
    also run that set's extra actions (recovery, docs/shield.md); ``actions``
    and :meth:`velocity` are then the whole table, so an action index may be
    one the navigator itself never picks.
    """

    def __init__(
        self, nav: Navigator, config: ShieldConfig | None = None, actions: ShieldActions = None
    ) -> None:
        self.nav = nav
        self.shield = navigator_shield(nav, config, actions)
        self.actions = self.shield.actions
        self._velocities = [(float(v), float(w)) for v, w in self.actions]
        self.dt = nav.dt
        self.plan = self.shield.new_plan(0)
        self._rec_one = recovery_rank(nav, self.shield)  # act's held turn
        self._rec = recovery_rank(nav, self.shield)  # the batch's, one per row

    def reset(self) -> None:
        """Forget the plans and held turns (every robot starts anew)."""
        self.shield.reset_one()
        self.plan = self.shield.new_plan(0)
        for rec in (self._rec_one, self._rec):
            if rec is not None:
                rec.reset(0)

    @classmethod
    def load(
        cls,
        folder: str | Path,
        backend: str = "auto",
        config: ShieldConfig | None = None,
        actions: ShieldActions = None,
    ) -> ShieldedNavigator:
        """Read a ``daac export`` folder (:meth:`Navigator.load`) and put the shield in front."""
        return cls(Navigator.load(folder, backend), config, actions)

    def act(self, scan: npt.ArrayLike, goal: npt.ArrayLike) -> int:
        """The action that runs for one robot (the navigator's fast path, then the shield).

        With ``ShieldConfig.rank = "goal"`` the allowed actions are ranked by the
        Goal network's Q, which only the batched path returns.
        """
        if self.shield.config.rank == "goal":
            d = self.nav.decide(scan, goal)
            sc = np.asarray(scan, dtype=np.float64)  # after the navigator checked it
            return self.shield.decide_one(sc, int(d.action[0]), d.q_g[0], self._rec_one)
        q = self.nav.q_one(scan, goal)
        sc = np.asarray(scan, dtype=np.float64)
        return self.shield.decide_one(sc, int(np.argmax(q)), q, self._rec_one)

    def decide(self, scans: npt.ArrayLike, goals: npt.ArrayLike) -> tuple[Decision, np.ndarray]:
        """The navigator's decisions (N robots) and the actions (N,) the shield lets run."""
        d = self.nav.decide(scans, goals)
        sc = np.asarray(scans, dtype=np.float64).reshape(len(d.action), -1)
        self.plan = self.shield.plan_for(self.plan, len(sc))
        rank = d.q_g if self.shield.config.rank == "goal" else d.q
        action = self.shield.decide_with_recovery(sc, d.action, rank, self.plan, self._rec).action
        return d, action

    def act_batch(self, scans: npt.ArrayLike, goals: npt.ArrayLike) -> np.ndarray:
        """Actions (N,) int64 that run for N robots."""
        return self.decide(scans, goals)[1]

    def velocity(self, action: int) -> tuple[float, float]:
        """(v m/s, w rad/s) of an action index (of the shield's table: recovery included)."""
        return table_velocity(self._velocities, action)
