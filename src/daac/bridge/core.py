"""The robot loop without ROS: scans and odometry in, velocity commands out.

:class:`NavBridge` holds the latest scan (already on the network's layout)
and pose, a queue of goals or one global planner's path, and a
:class:`~daac.runtime.Navigator`. A ROS node
(``daac.ros.ros1``, ``daac.ros.ros2``) feeds it messages and publishes what
:meth:`NavBridge.decide` returns every ``dt``; :meth:`NavBridge.stale` is the
watchdog, polled faster, that zeroes the velocity as soon as the scan or the
odometry is older than its timeout. All times are the caller's clock in
seconds, taken when a message is *received* (header stamps from another
machine's clock would make the watchdog depend on clock sync).

Path following (:meth:`NavBridge.on_path`, a nav_msgs/Path from move_base or
Nav2's planner server) is the simulator's ``--planner astar`` follower
(``waypoint_distance: path``) without its costmap: the navigator is told the
point ``lookahead`` metres ahead along the path from the robot's projection, at
the distance min(lookahead, max(path length left, straight distance to the end)),
so eq. (15)'s D_g fires only near the path's end, its goal, and not where the robot
merely projects onto the end from afar (the simulator replans there, this bridge
does not). There is no map on the robot, so no line-of-sight check
pulls the carrot in at a corner: the planner's path must keep corners wide enough.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from daac.bridge.scan import LaserScanLike, ScanAdapter
from daac.errors import DaacInputError
from daac.runtime.inputs import finite_number, real_number
from daac.runtime.navigator import Decision, Navigator
from daac.runtime.path import (
    LOOKAHEAD,
    REPLAN_DISTANCE,
    ROTATE_TO_PATH,
    PathFollower,
    densify,
    keep_rotating,
    turning_radius,
)

# Seconds: a 5 Hz lidar (LDS-01) sends every 0.2 s; one late scan is tolerated.
SCAN_TIMEOUT: float = 0.35
ODOM_TIMEOUT: float = 0.35
HELD_MAX: int = 16  # goals / paths kept while waiting for the first odometry
# Metres: the largest coordinate of a goal, path point or pose. The networks read float32,
# so a goal beyond float32's range reaches them as inf, and every decision is refused.
FLOAT32_MAX: float = float(np.finfo(np.float32).max)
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
            ``waiting for scan``, ``waiting for odom`` or ``goal reached``
            (a node's own stops: ``decision refused``, ``decision failed``).
        action: the action index when driving, else None.
        lam: DAAC's lambda (w_o / w_g) of the decision, else None.
        d_g, phi_g: the current goal in the robot frame, if any (on a path: the
            distance told, min(lookahead, max(path left, distance to the end)), and
            the carrot's bearing).
        events: goals reached during this call (dicts for the status topic).
        shielded: True if a shield replaced the proposal: the navigator's action, or
            the in-place turn toward a new path (``rotate_to_path``); ``action`` is the
            index that ran either way.
        carrot: on a path, the point (x, y) the navigator steered for, else None.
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
    carrot: tuple[float, float] | None = None

    @property
    def is_stop(self) -> bool:
        return self.v == 0.0 and self.w == 0.0


@dataclass(frozen=True)
class GoalReply:
    """What :meth:`NavBridge.on_goal` (or :meth:`~NavBridge.on_path`) made of a goal (or
    path) message: a node logs ``log`` (as an error if ``refused``) and publishes
    ``event`` on its status topic, unless ``quiet`` (nothing new: the same path ignored
    again while the robot waits at its end)."""

    refused: bool
    log: str
    event: dict[str, Any]
    quiet: bool = False


class NavBridge:
    """Scans + odometry + goals -> velocity commands, with a watchdog and successive goals.

    Args:
        nav: the exported navigator.
        scan_timeout / odom_timeout: seconds after which a message is stale (> 0: NaN
            or inf would turn the watchdog off).
        c_reach: metres at which a goal counts as reached, > 0 (default: the export's
            task.c_reach).
        yaw_offset: the lidar's heading in the robot frame, radians within [-2 pi, 2 pi]
            (``lidar_yaw``, :class:`~daac.bridge.scan.ScanAdapter`).
        max_invalid: share of network beams a scan may lack a valid reading for, in [0, 1).
        shield: optional :data:`ActionFilter` run on every decision (its
            ``actions`` table, if it has one, turns its indices into velocities).
        queue_goals: a new goal joins the queue (True, Fig. 9's successive goals)
            or replaces every pending one (False, like move_base).
        lookahead: metres along a followed path to the carrot (default: the
            simulator planner's, ``PlannerConfig().lookahead`` = 2 m).
        rotate_to_path: radians, >= 0: a new path whose carrot bears more than this
            is turned to in place first (the simulator planner's rotation shim,
            ``PlannerConfig.rotate_to_path``, pi / 4), until the carrot bears within one
            decision of the turn; only with a shield that has in-place turns
            (``shield_actions`` spin-stop), which checks the turn like any action. 0: never.
        rotate_inside_turn: turn so also while the carrot lies inside a circle of the
            navigator's sharpest forward turn (``PlannerConfig.rotate_inside_turn``,
            true): forward arcs can only circle such a point (a path's end beside the
            robot).

    A path (:meth:`on_path`) and goals exclude each other: a path clears the
    pending goals, and a goal (:meth:`add_goal`, :meth:`on_goal`) clears the path.
    While a path leads, the navigator decides with the export's planner c_T
    (:meth:`~daac.runtime.Navigator.behind_planner`; its c_T where it has none).

    A parameter out of its range is one DaacInputError naming it, at construction; a
    goal, path point or pose that is not finite (or is beyond float32's range,
    :data:`FLOAT32_MAX`) and a time ``now`` that is not finite are refused where they come
    in, so the watchdog and the goal test never compare against NaN.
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
        lookahead: float = LOOKAHEAD,
        rotate_to_path: float = ROTATE_TO_PATH,
        rotate_inside_turn: bool = True,
    ) -> None:
        self.lookahead = positive_number(lookahead, "lookahead", "m")
        self.rotate_to_path = angle_number(rotate_to_path, "rotate_to_path")
        if not isinstance(rotate_inside_turn, bool):
            raise DaacInputError(
                f"{rotate_inside_turn!r}", field="rotate_inside_turn", expected="true or false"
            )
        self.rotate_inside_turn = rotate_inside_turn
        self._turn_radius = turning_radius(np.asarray(nav.actions, dtype=np.float64))
        self.scan_timeout = positive_number(scan_timeout, "scan_timeout", "s")
        self.odom_timeout = positive_number(odom_timeout, "odom_timeout", "s")
        if c_reach is None:
            self.c_reach = float(nav.task.get("c_reach", 0.3))
        else:
            self.c_reach = positive_number(
                c_reach, "c_reach", "m", ", or none for the export's task.c_reach"
            )
        self.nav = nav
        self.path_nav = nav.behind_planner()
        self.adapter = ScanAdapter(nav.lidar, yaw_offset, max_invalid, field=scan_field)
        self.shield = shield
        table = getattr(shield, "actions", None)  # the shield's (v, w) table, if its own
        self.shield_actions = None if table is None else tuple(map(tuple, table))
        self._spins = in_place_turns(self.shield_actions, nav.num_actions)  # side -> index
        self._rotating = False  # the rotation shim's in-place turn under way
        self.queue_goals = queue_goals
        self.scan: np.ndarray | None = None
        self.scan_time = -math.inf
        self.pose: tuple[float, float, float] | None = None
        self.odom_time = -math.inf
        self.goals: deque[tuple[float, float]] = deque()
        self.reached = 0
        self.refused_scans = 0
        self.path: PathFollower | None = None
        self._path_new = False  # the next projection searches the whole path
        self._reached_end: tuple[float, float] | None = None  # the last path's, while there
        self.held: list[tuple[str, Any, str]] = []  # messages waiting for the first odometry
        self._ignore_said = False  # a path was ignored since the last arrival

    # -- inputs -----------------------------------------------------------------------
    def on_scan(self, msg: LaserScanLike, now: float) -> np.ndarray:
        """Take a scan received at ``now``; raises DaacInputError (and keeps the previous
        one) if it is refused."""
        try:
            when = _time(now)
            ranges = self.adapter.convert(msg)
        except Exception:
            self.refused_scans += 1
            raise
        self.scan, self.scan_time = ranges, when
        return ranges

    def on_odom(self, x: float, y: float, yaw: float, now: float) -> None:
        """Take the robot's pose (x, y metres, yaw radians) in the goals' frame, received at
        ``now``. A pose that is not finite (or beyond :data:`FLOAT32_MAX`) is one
        DaacInputError naming ``odom``, and the previous pose is kept with its time, so the
        watchdog stops the robot if the odometry stays bad (a NaN pose would have had
        every goal count as reached)."""
        when = _time(now)
        pose = (_coordinate(x, "x", "odom"), _coordinate(y, "y", "odom"))
        heading = _coordinate(yaw, "yaw", "odom", "a finite heading in radians")
        self.pose, self.odom_time = (*pose, heading), when
        if self._reached_end is not None:  # left the last path's end: it may be reached anew
            rx, ry = self._reached_end
            if math.hypot(self.pose[0] - rx, self.pose[1] - ry) > self.c_reach:
                self._reached_end = None

    def add_goal(self, x: float, y: float) -> None:
        """Queue a goal (or replace the pending ones, with ``queue_goals=False``); a path
        being followed is dropped. A goal that is not finite, or is beyond float32's
        range (:data:`FLOAT32_MAX`), is one DaacInputError naming ``goal``, and nothing
        changes: queued, it would have had every decision refused (inf) or been reached
        at once (NaN)."""
        goal = (_coordinate(x, "x", "goal"), _coordinate(y, "y", "goal"))
        if not self.queue_goals:
            self.goals.clear()
        self.path = None
        self._reached_end = None
        self.goals.append(goal)

    def clear_goals(self) -> None:
        self.goals.clear()

    def set_path(self, points: Any) -> PathFollower | None:
        """Follow ``points`` (M, 2), in the pose's frame, to its last point; the pending
        goals are dropped. An empty path clears the path (the robot then stops) and
        returns None; a path whose end the robot has just reached
        (:meth:`already_reached`) changes nothing and returns None too. The points are
        :func:`~daac.runtime.path.densify`'d, so a sparse path (three corners) projects
        as finely as a planner's grid path. Anything but M rows of two numbers (x, y) is
        refused: (x, y, z) poses are not silently reshaped into other points."""
        pts = _path_points(points)
        if len(pts) and self.already_reached(pts[-1]):
            return None
        return self._follow_points(pts)

    def _follow_points(self, pts: np.ndarray) -> PathFollower | None:
        """Follow the checked points ``pts`` (M, 2) (:func:`_path_points`); none clears."""
        if len(pts) == 0:
            self.path = None
            return None
        self.goals.clear()
        self.path = PathFollower(densify(pts), self.lookahead, REPLAN_DISTANCE)
        self._path_new = True
        return self.path

    def already_reached(self, end: Any) -> bool:
        """True if ``end`` is (within c_reach) the end of the last path reached and the
        robot has stayed within c_reach of it since: a planner that republishes its path
        after the arrival does not have it reached (and counted) again."""
        if self._reached_end is None or self.pose is None:
            return False
        ex, ey = (float(v) for v in end)
        rx, ry = self._reached_end
        near_pose = math.hypot(self.pose[0] - rx, self.pose[1] - ry) <= self.c_reach
        return near_pose and math.hypot(ex - rx, ey - ry) <= self.c_reach

    def on_goal(self, x: float, y: float, frame: str, pose_frame: str) -> GoalReply:
        """Take a goal message at (x, y) in ``frame``: queued (``add_goal``) if it is in
        ``pose_frame``, the frame of the pose the bridge drives by, else refused (the bridge
        does no tf lookup). An empty frame on either side is taken as that frame, except
        that before the first odometry a goal naming a frame is held when ``pose_frame``
        is empty (the odometry's frame is not known yet) and judged by
        :meth:`release_held` once it is; a leading ``/`` (ROS 1 style) does not count.
        The reply is what a node logs and publishes; a goal that ends a path being
        followed says so (``"path cleared": true``). A goal :meth:`add_goal` refuses (NaN,
        inf, beyond float32) is refused in any frame, as :meth:`on_path` refuses such
        points (``{"event": "goal refused", "error": ...}``)."""
        try:
            x, y = _coordinate(x, "x", "goal"), _coordinate(y, "y", "goal")
        except DaacInputError as exc:
            return GoalReply(
                True, f"daac: goal refused: {exc}", {"event": "goal refused", "error": str(exc)}
            )
        if _early(frame, pose_frame, self.pose is not None):
            return self._hold("goal", (x, y), frame)
        refused = _refuse("goal", frame, pose_frame)
        if refused is not None:
            return refused
        had_path = self.path is not None
        self.add_goal(x, y)
        pending = len(self.goals)
        event: dict[str, Any] = {"event": "goal queued", "goal": [float(x), float(y)]}
        event["pending"] = pending
        if had_path:
            event["path cleared"] = True
        return GoalReply(
            False,
            f"daac: goal ({x:.2f}, {y:.2f}) queued, {pending} pending"
            + (" (the path is dropped)" if had_path else ""),
            event,
        )

    def _hold(self, kind: str, payload: Any, frame: str) -> GoalReply:
        """Keep a ``kind`` message naming ``frame`` until the first odometry says the
        pose's frame (the last :data:`HELD_MAX` are kept, in order)."""
        self.held = [*self.held, (kind, payload, frame)][-HELD_MAX:]
        return GoalReply(
            False,
            f"daac: {kind} in frame '{frame}' held until the first odometry (the pose's frame"
            " is not known yet)",
            {"event": f"{kind} held", "frame": frame, "reason": "no odometry yet"},
        )

    def release_held(self, pose_frame: str) -> list[GoalReply]:
        """Once odometry has come, judge the held goals and paths in arrival order by the
        frame rule against ``pose_frame``; their replies, for the node to publish."""
        if self.pose is None or not self.held:
            return []
        held, self.held = self.held, []
        out = []
        for kind, payload, frame in held:
            if kind == "goal":
                out.append(self.on_goal(payload[0], payload[1], frame, pose_frame))
            else:
                out.append(self.on_path(payload, frame, pose_frame))
        return out

    def on_path(self, points: Any, frame: str, pose_frame: str) -> GoalReply:
        """Take a path message (points (M, 2) in ``frame``; a nav_msgs/Path's poses): followed
        (:meth:`set_path`) if it is in ``pose_frame``, else refused, by :meth:`on_goal`'s
        frame rule. An empty path clears the path being followed (``path cleared``); a
        path clears the pending goals. The reply is what a node logs and publishes."""
        if _early(frame, pose_frame, self.pose is not None):
            return self._hold("path", points, frame)
        refused = _refuse("path", frame, pose_frame)
        if refused is not None:
            return refused
        try:
            pts = _path_points(points)
        except DaacInputError as exc:
            return GoalReply(
                True, f"daac: path refused: {exc}", {"event": "path refused", "error": str(exc)}
            )
        if len(pts) and self.already_reached(pts[-1]):
            end = [float(v) for v in pts[-1]]
            said, self._ignore_said = self._ignore_said, True  # once per arrival
            return GoalReply(
                False,
                f"daac: path to ({end[0]:.2f}, {end[1]:.2f}) ignored: reached already",
                {"event": "path ignored", "goal": end, "reason": "reached already"},
                quiet=said,
            )
        follower = self._follow_points(pts)  # checked and not reached already, above
        if follower is None:
            return GoalReply(False, "daac: empty path: path cleared", {"event": "path cleared"})
        end = [float(v) for v in follower.path[-1]]
        n, length = len(pts), round(follower.length, 3)
        event = {"event": "path accepted", "goal": end, "length": length, "points": n}
        return GoalReply(
            False,
            f"daac: path of {n} points ({length:.2f} m) to ({end[0]:.2f}, {end[1]:.2f}) followed",
            event,
        )

    # -- outputs ----------------------------------------------------------------------
    def stale(self, now: float) -> str | None:
        """The watchdog: why the robot must not move now, or None; a ``now`` that is not
        finite is one DaacInputError (a NaN time would never be stale)."""
        now = _time(now)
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
            return self.halt(Command(0.0, 0.0, why))
        assert self.pose is not None and self.scan is not None
        x, y, yaw = self.pose
        if self.path is not None:
            return self._follow(self.path, x, y, yaw, now)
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
            return self.halt(Command(0.0, 0.0, reason, events=events))
        return self._drive(self.nav, d_g, phi_g, events)

    def _follow(self, f: PathFollower, x: float, y: float, yaw: float, now: float) -> Command:
        """On a path: stop at its end (reached), else drive to the carrot (module docstring)."""
        gx, gy = (float(v) for v in f.path[-1])
        d_end = math.hypot(gx - x, gy - y)
        if d_end <= self.c_reach:
            self.path = None
            self._reached_end, self._ignore_said = (gx, gy), False  # a new arrival
            self.reached += 1
            event = {"event": "goal reached", "goal": [gx, gy], "distance": round(d_end, 3)}
            event.update(reached=self.reached, remaining=0, path=True, time=now)
            return self.halt(Command(0.0, 0.0, "goal reached", events=[event]))
        xy = np.array([x, y])
        if self._path_new:  # a new path (or the same one sent again): start where the robot is
            if len(f.path) == 1:  # one point: the path from the robot to it
                f = self.path = PathFollower(
                    densify(np.vstack([xy, f.path[0]])), f.lookahead, REPLAN_DISTANCE
                )
            f.k = pick_up(f.path, xy, REPLAN_DISTANCE)
            self._path_new, new = False, True
        else:
            new = False
        carrot, _, left = f.update(xy)
        # the path left, but never less than the end's real distance: a robot beside or
        # past the end (projected onto it, left 0) must not have eq. (15) drop avoidance
        told = min(self.lookahead, max(left, d_end))
        d_c, phi = goal_polar(x, y, yaw, float(carrot[0]), float(carrot[1]))
        spin = 0.0
        if self._spins:  # only a shield with in-place turns runs the rotation shim
            towards = math.copysign(1.0, phi)
            self._rotating = keep_rotating(
                self._rotating, new, d_c * math.cos(phi), d_c * math.sin(phi), phi,
                threshold=self.rotate_to_path, inside_turn=self.rotate_inside_turn,
                radius=self._turn_radius, until=self._spin_step(towards),
            )  # fmt: skip
            spin = towards if self._rotating else 0.0
        cmd = self._drive(self.path_nav, told, phi, [], spin=spin)
        cmd.carrot = (float(carrot[0]), float(carrot[1]))
        return cmd

    def _spin_step(self, side: float) -> float:
        """Radians one decision of the shield's in-place turn to ``side`` (+1 left) turns."""
        assert self.shield_actions is not None
        return abs(self.shield_actions[self._spins[side]][1]) * self.nav.dt

    def _drive(
        self,
        nav: Navigator,
        d_g: float,
        phi_g: float,
        events: list[dict[str, Any]],
        spin: float = 0.0,
    ) -> Command:
        """The navigator's (and the shield's) action for a goal at (d_g, phi_g); ``spin``
        (+1 left, -1 right) proposes the shield's in-place turn to that side instead."""
        assert self.scan is not None
        d = nav.decide(self.scan[None], np.array([[d_g, phi_g]], dtype=np.float32))
        action = int(d.action[0])
        shielded = False
        if self.shield is not None:
            proposed = np.array([self._spins[spin]]) if spin else d.action
            one = Decision(proposed, d.lam, d.v_o, d.q_g, d.q_o, d.q)
            chosen = int(self.shield(self.scan, one))
            shielded, action = chosen != int(proposed[0]), chosen
        if self.shield_actions is not None and action >= self.nav.num_actions:
            v, w = self.shield_actions[action]  # a recovery action the navigator has not
        else:
            v, w = self.nav.velocity(action)
        return Command(
            v, w, "drive", action, float(d.lam[0]), d_g, phi_g, events, shielded=shielded
        )

    def halt(self, cmd: Command) -> Command:
        """``cmd``, a stop: the shield's memory of the robot's motion (if it has one) is
        stale now. A node stopping the robot on its own (a refused decision) calls it too."""
        reset = getattr(self.shield, "reset", None)
        if callable(reset):
            reset()
        return cmd


def in_place_turns(table: Any, n_nav: int) -> dict[float, int]:
    """The shield's in-place turns beyond the navigator's ``n_nav`` actions, by side: {+1.0:
    index of the first left turn (v = 0, w > 0), -1.0: the first right one}; {} without."""
    out: dict[float, int] = {}
    for i, (v, w) in enumerate(table or ()):
        if i >= n_nav and v == 0.0 and w != 0.0:
            out.setdefault(math.copysign(1.0, w), i)
    return out if len(out) == 2 else {}


def pick_up(path: np.ndarray, xy: np.ndarray, near: float) -> int:
    """The vertex at which a newly received ``path`` is picked up by a robot at ``xy``:
    going forward from vertex 0, the first local minimum of the distance to the robot
    among the vertices within ``near`` of it, so a path that doubles back close by (a
    hairpin) is not short-cut to its later leg; the nearest vertex of all when none is
    within ``near``."""
    d = np.hypot(*(path - xy).T)
    close = np.flatnonzero(d <= near)
    if len(close) == 0:
        return int(np.argmin(d))
    k = int(close[0])
    while k + 1 < len(d) and d[k + 1] < d[k]:
        k += 1
    return k


def _path_points(points: Any) -> np.ndarray:
    """``points`` as an (M, 2) float array (M may be 0), or one DaacInputError."""
    bad = DaacInputError(
        "the path is not a list of (x, y) points", field="path", expected="(M, 2) numbers"
    )
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise bad from None
    if pts.size == 0:
        pts = pts.reshape(0, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise bad
    if not np.isfinite(pts).all():
        raise DaacInputError("a path point is NaN or inf", field="path", expected=_COORDS)
    if pts.size and np.abs(pts).max() > FLOAT32_MAX:
        raise DaacInputError(
            f"a path point holds {np.abs(pts).max():g}, beyond float32's range",
            field="path",
            expected=_COORDS,
        )
    return pts


_COORDS = f"finite x, y in metres, within float32's range (|x|, |y| <= {FLOAT32_MAX:.4g})"


def _coordinate(value: object, name: str, field: str, expected: str = _COORDS) -> float:
    """``value``, the ``name`` (x, y, yaw) of a goal or pose, as a float; one DaacInputError
    naming ``field`` unless it is a real number, finite and within :data:`FLOAT32_MAX`."""
    if isinstance(value, np.integer):
        value = int(value)
    if not real_number(value):
        problem = f"{name} is {value!r}, not a number"
    elif not math.isfinite(value):
        problem = f"{name} is {value}"
    elif abs(value) > FLOAT32_MAX:
        problem = f"{name} is {value:g}, beyond float32's range"
    else:
        return float(value)
    raise DaacInputError(problem, field=field, expected=expected)


def angle_number(value: object, field: str) -> float:
    """``value`` as radians in [0, pi], or one DaacInputError naming ``field``."""
    if not finite_number(value, lo=0.0, hi=math.pi):
        raise DaacInputError(f"{value!r}", field=field, expected="radians in [0, pi] (0: never)")
    return float(value)


def positive_number(value: object, field: str, unit: str, default: str = "") -> float:
    """The parameter ``field`` (in ``unit``) as a float, or one DaacInputError naming it:
    a finite number > 0 (a NaN or infinite timeout, or rate, turns the watchdog off)."""
    if not finite_number(value, lo_open=0.0):
        raise DaacInputError(f"{value!r}", field=field, expected=f"a number > 0 ({unit}){default}")
    return float(value)


def _time(now: object) -> float:
    """A time ``now`` (the caller's clock, seconds) as a float, or one DaacInputError:
    a NaN or infinite time would keep every message fresh, the watchdog off."""
    if not finite_number(now):
        raise DaacInputError(
            f"{now!r}", field="now", expected="a finite time in seconds (the node's clock)"
        )
    return float(now)


def _early(frame: str, pose_frame: str, has_pose: bool) -> bool:
    """Whether a message naming ``frame`` came before the pose's frame is known: no
    odometry yet (``has_pose`` False) and no ``pose_frame`` (no goal_frame set)."""
    return bool(frame) and not pose_frame and not has_pose


def _refuse(kind: str, frame: str, pose_frame: str) -> GoalReply | None:
    """The refusal of a ``kind`` (goal, path) message in ``frame`` when the pose is in
    ``pose_frame`` (another frame: no tf lookup here), or None when they agree."""
    if frame and pose_frame and frame.lstrip("/") != pose_frame.lstrip("/"):
        return GoalReply(
            True,
            f"daac: {kind} refused: it is in frame '{frame}', the robot's pose in"
            f" '{pose_frame}' (send {kind}s in the pose's frame, or set goal_frame)",
            {"event": f"{kind} refused", "frame": frame, "expected": pose_frame},
        )
    return None
