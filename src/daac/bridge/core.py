"""The robot loop without ROS: scans and odometry in, velocity commands out.

:class:`NavBridge` holds the latest scan (already on the network's layout)
and pose, a queue of goals, and a :class:`~daac.runtime.Navigator`. A ROS node
(``daac.ros.ros1``, ``daac.ros.ros2``) feeds it messages and publishes what
:meth:`NavBridge.decide` returns every ``dt``; :meth:`NavBridge.stale` is the
watchdog, polled faster, that zeroes the velocity as soon as the scan or the
odometry is older than its timeout. All times are the caller's clock in
seconds, taken when a message is *received* (header stamps from another
machine's clock would make the watchdog depend on clock sync).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from daac.bridge.scan import LaserScanLike, ScanAdapter
from daac.runtime.navigator import Decision, Navigator

# Seconds: a 5 Hz lidar (LDS-01) sends every 0.2 s; one late scan is tolerated.
SCAN_TIMEOUT: float = 0.35
ODOM_TIMEOUT: float = 0.35
# A shield: (scan on the layout (beams,), the decision of one robot) -> action to run. It
# may carry ``actions``, the (v, w) table its indices refer to (a shield with recovery
# actions returns indices beyond the navigator's), and ``reset()``, its memory of the
# robot's motion, which the bridge clears whenever it stops the robot.
ActionFilter = Callable[[np.ndarray, Decision], int]


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a quaternion, radians in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def goal_polar(x: float, y: float, yaw: float, gx: float, gy: float) -> tuple[float, float]:
    """(d_g, phi_g): distance and bearing (robot frame, (-pi, pi]) of a goal (the envs' rule)."""
    dx, dy = gx - x, gy - y
    a = math.atan2(dy, dx) - yaw
    return math.hypot(dx, dy), math.atan2(math.sin(a), math.cos(a))


@dataclass
class Command:
    """What to publish: velocities and why.

    Attributes:
        v, w: linear (m/s) and angular (rad/s) velocity.
        reason: ``drive``, ``no goal``, ``stale scan``, ``stale odom``,
            ``waiting for scan``, ``waiting for odom`` or ``goal reached``.
        action: the action index when driving, else None.
        lam: DAAC's lambda (w_o / w_g) of the decision, else None.
        d_g, phi_g: the current goal in the robot frame, if any.
        events: goals reached during this call (dicts for the status topic).
        shielded: True if a shield replaced the navigator's action.
    """

    v: float
    w: float
    reason: str
    action: int | None = None
    lam: float | None = None
    d_g: float | None = None
    phi_g: float | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    shielded: bool = False

    @property
    def is_stop(self) -> bool:
        return self.v == 0.0 and self.w == 0.0


@dataclass(frozen=True)
class GoalReply:
    """What :meth:`NavBridge.on_goal` made of a goal message: a node logs ``log`` (as an
    error if ``refused``) and publishes ``event`` on its status topic."""

    refused: bool
    log: str
    event: dict[str, Any]


class NavBridge:
    """Scans + odometry + goals -> velocity commands, with a watchdog and successive goals.

    Args:
        nav: the exported navigator.
        scan_timeout / odom_timeout: seconds after which a message is stale.
        c_reach: metres at which a goal counts as reached (default: the export's task.c_reach).
        yaw_offset: the lidar's heading in the robot frame, radians.
        max_invalid: share of network beams a scan may lack a valid reading for.
        shield: optional :data:`ActionFilter` run on every decision (its
            ``actions`` table, if it has one, turns its indices into velocities).
        queue_goals: a new goal joins the queue (True, Fig. 9's successive goals)
            or replaces every pending one (False, like move_base).
    """

    def __init__(
        self,
        nav: Navigator,
        *,
        scan_timeout: float = SCAN_TIMEOUT,
        odom_timeout: float = ODOM_TIMEOUT,
        c_reach: float | None = None,
        yaw_offset: float = 0.0,
        max_invalid: float = 0.25,
        shield: ActionFilter | None = None,
        queue_goals: bool = True,
        scan_field: str = "scan",
    ) -> None:
        self.nav = nav
        self.adapter = ScanAdapter(nav.lidar, yaw_offset, max_invalid, field=scan_field)
        self.scan_timeout, self.odom_timeout = float(scan_timeout), float(odom_timeout)
        self.c_reach = float(c_reach if c_reach is not None else nav.task.get("c_reach", 0.3))
        self.shield = shield
        table = getattr(shield, "actions", None)  # the shield's (v, w) table, if its own
        self.shield_actions = None if table is None else tuple(map(tuple, table))
        self.queue_goals = queue_goals
        self.scan: np.ndarray | None = None
        self.scan_time = -math.inf
        self.pose: tuple[float, float, float] | None = None
        self.odom_time = -math.inf
        self.goals: deque[tuple[float, float]] = deque()
        self.reached = 0
        self.refused_scans = 0

    # -- inputs -----------------------------------------------------------------------
    def on_scan(self, msg: LaserScanLike, now: float) -> np.ndarray:
        """Take a scan; raises DaacInputError (and keeps the previous one) if it is refused."""
        try:
            ranges = self.adapter.convert(msg)
        except Exception:
            self.refused_scans += 1
            raise
        self.scan, self.scan_time = ranges, float(now)
        return ranges

    def on_odom(self, x: float, y: float, yaw: float, now: float) -> None:
        """Take the robot's pose (x, y metres, yaw radians) in the goals' frame."""
        self.pose, self.odom_time = (float(x), float(y), float(yaw)), float(now)

    def add_goal(self, x: float, y: float) -> None:
        """Queue a goal (or replace the pending ones, with ``queue_goals=False``)."""
        if not self.queue_goals:
            self.goals.clear()
        self.goals.append((float(x), float(y)))

    def clear_goals(self) -> None:
        self.goals.clear()

    def on_goal(self, x: float, y: float, frame: str, pose_frame: str) -> GoalReply:
        """Take a goal message at (x, y) in ``frame``: queued (``add_goal``) if it is in
        ``pose_frame``, the frame of the pose the bridge drives by, else refused (the bridge
        does no tf lookup). An empty frame on either side is taken as that frame; a leading
        ``/`` (ROS 1 style) does not count. The reply is what a node logs and publishes."""
        if frame and pose_frame and frame.lstrip("/") != pose_frame.lstrip("/"):
            return GoalReply(
                True,
                f"daac: goal refused: it is in frame '{frame}', the robot's pose in"
                f" '{pose_frame}' (send goals in the pose's frame, or set goal_frame)",
                {"event": "goal refused", "frame": frame, "expected": pose_frame},
            )
        self.add_goal(x, y)
        pending = len(self.goals)
        return GoalReply(
            False,
            f"daac: goal ({x:.2f}, {y:.2f}) queued, {pending} pending",
            {"event": "goal queued", "goal": [float(x), float(y)], "pending": pending},
        )

    # -- outputs ----------------------------------------------------------------------
    def stale(self, now: float) -> str | None:
        """The watchdog: why the robot must not move now, or None."""
        if self.scan is None:
            return "waiting for scan"
        if self.pose is None:
            return "waiting for odom"
        if now - self.scan_time > self.scan_timeout:
            return "stale scan"
        if now - self.odom_time > self.odom_timeout:
            return "stale odom"
        return None

    def decide(self, now: float) -> Command:
        """The command for the next ``dt``: stop when stale, idle or arrived, else DAAC's action."""
        events: list[dict[str, Any]] = []
        why = self.stale(now)
        if why is not None:
            return self._halt(Command(0.0, 0.0, why))
        assert self.pose is not None and self.scan is not None
        x, y, yaw = self.pose
        while self.goals:
            gx, gy = self.goals[0]
            d_g, phi_g = goal_polar(x, y, yaw, gx, gy)
            if d_g > self.c_reach:
                break
            self.goals.popleft()
            self.reached += 1
            events.append(
                {
                    "event": "goal reached",
                    "goal": [gx, gy],
                    "distance": round(d_g, 3),
                    "reached": self.reached,
                    "remaining": len(self.goals),
                    "time": now,
                }
            )
        if not self.goals:
            reason = "goal reached" if events else "no goal"
            return self._halt(Command(0.0, 0.0, reason, events=events))
        d = self.nav.decide(self.scan[None], np.array([[d_g, phi_g]], dtype=np.float32))
        action = int(d.action[0])
        shielded = False
        if self.shield is not None:
            one = Decision(d.action, d.lam, d.v_o, d.q_g, d.q_o, d.q)
            chosen = int(self.shield(self.scan, one))
            shielded, action = chosen != action, chosen
        if self.shield_actions is not None and action >= self.nav.num_actions:
            v, w = self.shield_actions[action]  # a recovery action the navigator has not
        else:
            v, w = self.nav.velocity(action)
        return Command(
            v, w, "drive", action, float(d.lam[0]), d_g, phi_g, events, shielded=shielded
        )

    def _halt(self, cmd: Command) -> Command:
        """A stop: the shield's memory of the robot's motion (if it has one) is stale now."""
        reset = getattr(self.shield, "reset", None)
        if callable(reset):
            reset()
        return cmd
