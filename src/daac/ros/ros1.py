"""The DAAC navigator as a ROS 1 node (rospy): ``daac-ros1`` or ``python -m daac.ros.ros1``.

Subscribes ``~scan_topic`` (sensor_msgs/LaserScan, default /scan),
``~odom_topic`` (nav_msgs/Odometry, /odom), ``~goal_topic``
(geometry_msgs/PoseStamped, /move_base_simple/goal: rviz's "2D Nav Goal") and
``~path_topic`` (nav_msgs/Path, plan: a global planner's path, followed to its
end with a lookahead carrot, :meth:`daac.bridge.NavBridge.on_path`); publishes
``~cmd_vel_topic`` (geometry_msgs/Twist, /cmd_vel) every ``dt`` (5 Hz) and
``~status_topic`` (std_msgs/String, JSON events: goal queued / refused / reached,
path accepted / refused / cleared / ignored, scan refused, watchdog). Every decision is
logged with its lambda and action (and the carrot, on a path).

Private parameters (``_name:=value`` on the command line, or a launch file):

    navigator      folder written by `daac export` (default: export the shipped
                   default setup, ensemble, once, which needs torch)
    backend        auto | numpy | onnxruntime
    rate           decisions per second (default 1 / the export's dt = 5)
    watchdog_rate  staleness checks per second (20)
    scan_timeout / odom_timeout   seconds (0.35)
    c_reach        metres at which a goal is reached (the export's, 0.3)
    lidar_yaw      the lidar's heading on the robot, radians (0)
    max_invalid    share of beams a scan may lack a reading for (0.25)
    queue_goals    true: goals queue up (Fig. 9); false: a new goal replaces them
    goals          [[x, y], ...] queued at start, in the odometry frame
    goal_frame     frame goals and paths must be in (default: the odometry's frame_id)
    lookahead      metres along a path to the carrot (2, the simulator planner's)
    shield         true: the safety shield (daac.safety) filters every action (false)
    shield_actions with shield: an action set extending the export's whose extra actions
                   only the shield runs (recovery: spin-stop = stop, rotate in place; "")
    scan_topic, odom_topic, goal_topic, path_topic, cmd_vel_topic, status_topic
"""

from __future__ import annotations

import json
import sys
import threading
from typing import Any

from daac.bridge import Command, GoalReply, NavBridge, yaw_from_quaternion
from daac.errors import DaacInputError
from daac.ros._ros1 import import_rospy
from daac.ros.cache import default_navigator
from daac.ros.shielded import bridge_shield
from daac.runtime import Navigator
from daac.runtime.path import LOOKAHEAD


class Ros1Navigator:
    """Wires a :class:`NavBridge` to rospy subscribers, publishers and timers."""

    def __init__(self) -> None:
        rospy = import_rospy()
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry, Path
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        self.rospy, self.Twist, self.String = rospy, Twist, String
        p = lambda name, default: rospy.get_param("~" + name, default)  # noqa: E731
        folder = p("navigator", "") or str(default_navigator())
        self.nav = Navigator.load(folder, backend=p("backend", "auto"))
        scan_topic = p("scan_topic", "/scan")
        self.bridge = NavBridge(
            self.nav,
            scan_timeout=float(p("scan_timeout", 0.35)),
            odom_timeout=float(p("odom_timeout", 0.35)),
            c_reach=p("c_reach", None),
            yaw_offset=float(p("lidar_yaw", 0.0)),
            max_invalid=float(p("max_invalid", 0.25)),
            queue_goals=bool(p("queue_goals", True)),
            scan_field=scan_topic,
            shield=bridge_shield(self.nav, bool(p("shield", False)), str(p("shield_actions", ""))),
            lookahead=p("lookahead", LOOKAHEAD),  # NavBridge checks it: one clear error
        )
        self.goal_frame: str = p("goal_frame", "")
        self.odom_frame = ""
        for g in p("goals", []) or []:
            self.bridge.add_goal(float(g[0]), float(g[1]))
        self.lock = threading.Lock()
        self.last = Command(0.0, 0.0, "start")
        self.cmd_pub = rospy.Publisher(p("cmd_vel_topic", "/cmd_vel"), Twist, queue_size=1)
        self.status_pub = rospy.Publisher(p("status_topic", "~status"), String, queue_size=20)
        rospy.Subscriber(scan_topic, LaserScan, self.on_scan, queue_size=1)
        rospy.Subscriber(p("odom_topic", "/odom"), Odometry, self.on_odom, queue_size=1)
        rospy.Subscriber(p("goal_topic", "/move_base_simple/goal"), PoseStamped, self.on_goal)
        path_topic = p("path_topic", "plan")
        rospy.Subscriber(path_topic, Path, self.on_path, queue_size=1)
        rate = float(p("rate", 1.0 / self.nav.dt))
        rospy.Timer(rospy.Duration(1.0 / rate), self.on_decide)
        rospy.Timer(rospy.Duration(1.0 / float(p("watchdog_rate", 20.0))), self.on_watchdog)
        rospy.on_shutdown(lambda: self.cmd_pub.publish(Twist()))
        rospy.loginfo(
            f"daac: navigator {folder} ({self.nav.summary()}), "
            f"{rate:g} Hz, scan {scan_topic}, paths {path_topic}, goals queued:"
            f" {len(self.bridge.goals)}"
        )

    # -- callbacks ---------------------------------------------------------------------
    def status(self, event: dict[str, Any]) -> None:
        self.status_pub.publish(self.String(data=json.dumps(event)))

    def report(self, reply: GoalReply) -> None:
        """Log and publish what the bridge made of a goal or path (nothing if quiet)."""
        if not reply.quiet:
            (self.rospy.logerr if reply.refused else self.rospy.loginfo)(reply.log)
            self.status(reply.event)

    def on_scan(self, msg: Any) -> None:
        now = self.rospy.get_time()
        try:
            with self.lock:
                self.bridge.on_scan(msg, now)
        except DaacInputError as exc:
            self.rospy.logerr(f"daac: scan refused: {exc}")
            self.status({"event": "scan refused", "error": str(exc), "time": now})

    def on_odom(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        pos = msg.pose.pose.position
        with self.lock:
            self.odom_frame = msg.header.frame_id
            self.bridge.on_odom(
                pos.x, pos.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), self.rospy.get_time()
            )
            replies = self.bridge.release_held(self.goal_frame or self.odom_frame)
        for reply in replies:  # goals / paths that came before the first odometry
            self.report(reply)

    def on_goal(self, msg: Any) -> None:
        p = msg.pose.position
        with self.lock:
            pose_frame = self.goal_frame or self.odom_frame
            reply = self.bridge.on_goal(p.x, p.y, msg.header.frame_id, pose_frame)
        self.report(reply)

    def on_path(self, msg: Any) -> None:
        points = [(q.pose.position.x, q.pose.position.y) for q in msg.poses]
        with self.lock:
            pose_frame = self.goal_frame or self.odom_frame
            reply = self.bridge.on_path(points, msg.header.frame_id, pose_frame)
        self.report(reply)

    def publish(self, cmd: Command) -> None:
        t = self.Twist()
        t.linear.x, t.angular.z = cmd.v, cmd.w
        self.cmd_pub.publish(t)
        if cmd.reason.startswith("stale") and cmd.reason != self.last.reason:
            self.rospy.logwarn(f"daac: watchdog: {cmd.reason}, velocity zeroed")
            self.status({"event": "watchdog", "reason": cmd.reason, "time": self.rospy.get_time()})
        self.last = cmd

    def on_decide(self, _event: Any = None) -> None:
        now = self.rospy.get_time()
        with self.lock:
            cmd = self.bridge.decide(now)
        self.publish(cmd)
        for e in cmd.events:
            self.rospy.loginfo(f"daac: goal {e['goal']} reached, {e['remaining']} to go")
            self.status(e)
        if cmd.reason == "drive":
            carrot = "" if cmd.carrot is None else " carrot ({:.2f}, {:.2f})".format(*cmd.carrot)
            self.rospy.loginfo(
                f"daac: action {cmd.action} (v {cmd.v:.2f}, w {cmd.w:+.2f}) lambda {cmd.lam:.4g}"
                f" d_g {cmd.d_g:.2f} phi_g {cmd.phi_g:+.2f}{carrot}"
            )
        elif cmd.reason != self.last_reason:
            self.rospy.loginfo(f"daac: stopped: {cmd.reason}")
        self.last_reason = cmd.reason

    last_reason = ""

    def on_watchdog(self, _event: Any = None) -> None:
        now = self.rospy.get_time()
        with self.lock:
            why = self.bridge.stale(now)
        if why is not None and not self.last.is_stop:
            self.publish(Command(0.0, 0.0, why))


def main(argv: list[str] | None = None) -> int:
    """Run the node until shutdown."""
    rospy = import_rospy()
    rospy.init_node("daac_navigator", argv=argv if argv is not None else sys.argv)
    try:
        Ros1Navigator()
    except DaacInputError as exc:
        rospy.logfatal(f"daac: {exc}")
        print(f"daac-ros1: error: {exc}", file=sys.stderr)
        return 2
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
