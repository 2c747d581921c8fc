"""What both ROS nodes do with each message, without either middleware.

:class:`NodeCore` holds a node's :class:`~daac.bridge.NavBridge` and its lock and turns
messages (anything shaped like sensor_msgs/LaserScan, nav_msgs/Odometry,
geometry_msgs/PoseStamped and nav_msgs/Path) and timer ticks into bridge calls,
velocity commands, log lines and JSON status events. The nodes (:mod:`daac.ros.ros1`,
:mod:`daac.ros.ros2`) keep only their glue: parameters, topics, timers, and the clock,
logger and publishers handed in here. No rospy or rclpy is imported, so
tests/test_ros_node_core.py runs this on plain Python objects.

No callback lets an exception leave the last velocity standing: a decision the bridge
refuses (:class:`~daac.errors.DaacInputError`) publishes a stop, logged and put on the
status topic; any other exception publishes a stop before it propagates. Status events
are strict JSON (:func:`daac._json_safe.json_safe`: NaN and inf are null).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from daac._json_safe import json_safe
from daac.bridge import Command, GoalReply, NavBridge, yaw_from_quaternion
from daac.bridge.core import positive_number
from daac.errors import DaacInputError
from daac.runtime.inputs import real_number


@dataclass(frozen=True)
class Logs:
    """A node's logger, as three functions of one line (rospy's loginfo / logwarn /
    logerr, or an rclpy logger's info / warning / error)."""

    info: Callable[[str], None]
    warning: Callable[[str], None]
    error: Callable[[str], None]


class NodeCore:
    """A node's callbacks on its bridge (see the module docstring).

    Args:
        bridge: the node's bridge (built from its parameters).
        clock: the node's time now, seconds.
        log: the node's logger.
        send: publishes one velocity command ``(v, w)`` on the command topic.
        status: publishes one JSON text on the status topic.
        goal_frame: the frame goals and paths must be in ("": the odometry's).
        say_stops: log each new reason the robot stands still (``stopped: ...``);
            the ROS 1 node does, the ROS 2 node never did.
    """

    def __init__(
        self,
        bridge: NavBridge,
        *,
        clock: Callable[[], float],
        log: Logs,
        send: Callable[[float, float], None],
        status: Callable[[str], None],
        goal_frame: str = "",
        say_stops: bool = True,
    ) -> None:
        self.bridge = bridge
        self.clock, self.log, self.send, self.publish_status = clock, log, send, status
        self.goal_frame = goal_frame
        self.say_stops = say_stops
        self.odom_frame = ""
        self.lock = threading.Lock()
        self.last = Command(0.0, 0.0, "start")
        self.last_reason = ""
        self.refusal = ""  # the last refused decision's error, said once until it changes

    @property
    def pose_frame(self) -> str:
        """The frame goals and paths are judged against: ``goal_frame``, else the odometry's."""
        return self.goal_frame or self.odom_frame

    def status(self, event: dict[str, Any]) -> None:
        """Publish ``event`` on the status topic as strict JSON (no bare NaN or Infinity,
        which rosbridge and JavaScript parsers refuse)."""
        self.publish_status(json.dumps(json_safe(event), allow_nan=False))

    def report(self, reply: GoalReply) -> None:
        """Log and publish what the bridge made of a goal or path (nothing if quiet)."""
        if not reply.quiet:
            (self.log.error if reply.refused else self.log.info)(reply.log)
            self.status(reply.event)

    def on_scan(self, msg: Any) -> None:
        """A LaserScan: into the bridge, or refused (logged, on the status topic)."""
        now = self.clock()
        try:
            with self.lock:
                self.bridge.on_scan(msg, now)
        except DaacInputError as exc:
            self.log.error(f"daac: scan refused: {exc}")
            self.status({"event": "scan refused", "error": str(exc), "time": now})

    def on_odom(self, msg: Any) -> None:
        """An Odometry: the pose and its frame; goals / paths held until now are judged. A
        pose the bridge refuses (NaN, inf) is logged and put on the status topic; the
        previous pose stays, so the watchdog stops the robot if the odometry stays bad."""
        now = self.clock()
        q, pos = msg.pose.pose.orientation, msg.pose.pose.position
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        try:
            with self.lock:
                self.bridge.on_odom(pos.x, pos.y, yaw, now)
                self.odom_frame = msg.header.frame_id
                replies = self.bridge.release_held(self.pose_frame)
        except DaacInputError as exc:
            self.log.error(f"daac: odometry refused: {exc}")
            self.status({"event": "odom refused", "error": str(exc), "time": now})
            return
        for reply in replies:  # goals / paths that came before the first odometry
            self.report(reply)

    def on_goal(self, msg: Any) -> None:
        """A PoseStamped goal: queued, held or refused, as the bridge says."""
        p = msg.pose.position
        with self.lock:
            reply = self.bridge.on_goal(p.x, p.y, msg.header.frame_id, self.pose_frame)
        self.report(reply)

    def on_path(self, msg: Any) -> None:
        """A nav_msgs/Path: followed, held, refused, cleared or ignored, as the bridge says."""
        points = [(q.pose.position.x, q.pose.position.y) for q in msg.poses]
        with self.lock:
            reply = self.bridge.on_path(points, msg.header.frame_id, self.pose_frame)
        self.report(reply)

    def publish(self, cmd: Command) -> None:
        """Send ``cmd``; a new watchdog stop is also logged and put on the status topic."""
        self.send(cmd.v, cmd.w)
        if cmd.reason.startswith("stale") and cmd.reason != self.last.reason:
            self.log.warning(f"daac: watchdog: {cmd.reason}, velocity zeroed")
            self.status({"event": "watchdog", "reason": cmd.reason, "time": self.clock()})
        self.last = cmd

    def on_decide(self, _event: Any = None) -> None:
        """The decision timer: one command, goals reached, and the decision's log line. A
        decision the bridge refuses is a stop (:meth:`refused`); any other exception
        publishes a stop first, then propagates (a rospy timer that raises never ticks
        again, and the last velocity must not stay on)."""
        now = self.clock()
        try:
            with self.lock:
                cmd = self.bridge.decide(now)
        except DaacInputError as exc:
            self.refused(exc, now)
            return
        except Exception:
            self.publish(Command(0.0, 0.0, "decision failed"))
            raise
        self.refusal = ""
        self.publish(cmd)
        for e in cmd.events:
            self.log.info(f"daac: goal {e['goal']} reached, {e['remaining']} to go")
            self.status(e)
        if cmd.reason == "drive":
            c = "" if cmd.carrot is None else " carrot ({:.2f}, {:.2f})".format(*cmd.carrot)
            self.log.info(
                f"daac: action {cmd.action} (v {cmd.v:.2f}, w {cmd.w:+.2f}) lambda {cmd.lam:.4g}"
                f" d_g {cmd.d_g:.2f} phi_g {cmd.phi_g:+.2f}{c}"
            )
        elif self.say_stops and cmd.reason != self.last_reason:
            self.log.info(f"daac: stopped: {cmd.reason}")
        self.last_reason = cmd.reason

    def on_watchdog(self, _event: Any = None) -> None:
        """The watchdog timer: zero the velocity once the scan or odometry is stale."""
        now = self.clock()
        try:
            with self.lock:
                why = self.bridge.stale(now)
        except DaacInputError as exc:  # the clock is not finite
            if not self.last.is_stop:
                self.refused(exc, now)
            return
        if why is not None and not self.last.is_stop:
            self.publish(Command(0.0, 0.0, why))

    def refused(self, exc: DaacInputError, now: float) -> None:
        """Stop the robot for a decision the bridge refused (``exc``): the stop is sent every
        time, the error logged and put on the status topic once until it changes."""
        with self.lock:
            cmd = self.bridge.halt(Command(0.0, 0.0, "decision refused"))
        self.publish(cmd)
        if str(exc) != self.refusal:
            self.log.error(f"daac: decision refused, velocity zeroed: {exc}")
            self.status({"event": "decision refused", "error": str(exc), "time": now})
        self.refusal = str(exc)
        self.last_reason = cmd.reason


def c_reach_param(value: Any) -> Any:
    """The nodes' ``c_reach`` parameter as :class:`~daac.bridge.NavBridge` takes it, one rule
    for both nodes: unset (ROS 1's default) or 0 (ROS 2's, since a ROS 2 parameter needs a
    typed default) is the export's task.c_reach (None); anything else is passed on, and
    the bridge refuses all but a finite number > 0 (a negative value is an error in both
    nodes: ROS 2 took the export's, ROS 1 never reached a goal)."""
    if value is None or (real_number(value) and value == 0):
        return None
    return value


def rate_param(value: Any, name: str) -> float:
    """A node's timer rate ``name`` (``rate``, ``watchdog_rate``; per second) as a float, or
    one DaacInputError naming it: a finite number > 0 (0 would divide by zero, NaN or inf
    leave the timer, the watchdog's too, without a period)."""
    return positive_number(value, name, "per second")
