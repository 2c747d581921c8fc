"""What both ROS nodes do with each message, without either middleware.

:class:`NodeCore` holds a node's :class:`~daac.bridge.NavBridge` and its lock and turns
messages (anything shaped like sensor_msgs/LaserScan, nav_msgs/Odometry,
geometry_msgs/PoseStamped and nav_msgs/Path) and timer ticks into bridge calls,
velocity commands, log lines and JSON status events. The nodes (:mod:`daac.ros.ros1`,
:mod:`daac.ros.ros2`) keep only their glue: parameters, topics, timers, and the clock,
logger and publishers handed in here. No rospy or rclpy is imported, so
tests/test_ros_node_core.py runs this on plain Python objects.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from daac.bridge import Command, GoalReply, NavBridge, yaw_from_quaternion
from daac.errors import DaacInputError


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

    @property
    def pose_frame(self) -> str:
        """The frame goals and paths are judged against: ``goal_frame``, else the odometry's."""
        return self.goal_frame or self.odom_frame

    def status(self, event: dict[str, Any]) -> None:
        """Publish ``event`` on the status topic as JSON."""
        self.publish_status(json.dumps(event))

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
        """An Odometry: the pose and its frame; goals / paths held until now are judged."""
        q, pos = msg.pose.pose.orientation, msg.pose.pose.position
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        with self.lock:
            self.odom_frame = msg.header.frame_id
            self.bridge.on_odom(pos.x, pos.y, yaw, self.clock())
            replies = self.bridge.release_held(self.pose_frame)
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
        """The decision timer: one command, goals reached, and the decision's log line."""
        now = self.clock()
        with self.lock:
            cmd = self.bridge.decide(now)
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
        with self.lock:
            why = self.bridge.stale(now)
        if why is not None and not self.last.is_stop:
            self.publish(Command(0.0, 0.0, why))
