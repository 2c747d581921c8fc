"""The DAAC navigator as a ROS 1 node (rospy): ``daac-ros1`` or ``python -m daac.ros.ros1``.

Subscribes ``~scan_topic`` (sensor_msgs/LaserScan, default /scan),
``~odom_topic`` (nav_msgs/Odometry, /odom), ``~goal_topic``
(geometry_msgs/PoseStamped, /move_base_simple/goal: rviz's "2D Nav Goal") and
``~path_topic`` (nav_msgs/Path, plan: a global planner's path, followed to its
end with a lookahead carrot, :meth:`daac.bridge.NavBridge.on_path`); publishes
``~cmd_vel_topic`` (geometry_msgs/Twist, /cmd_vel) every ``dt`` (5 Hz) and
``~status_topic`` (std_msgs/String, JSON events: goal queued / refused / reached,
path accepted / refused / cleared / ignored, scan refused, watchdog). Every decision is
logged with its lambda and action (and the carrot, on a path). The callbacks are
:class:`daac.ros.node_core.NodeCore`'s (shared with the ROS 2 node); this module is the
rospy glue.

Private parameters (``_name:=value`` on the command line, or a launch file):

    navigator      folder written by `daac export` (default: export the shipped
                   default setup, partner-crops, once, which needs torch)
    backend        auto | numpy | onnxruntime
    rate           decisions per second (default 1 / the export's dt = 5)
    watchdog_rate  staleness checks per second (20)
    scan_timeout / odom_timeout   seconds, > 0 (0.35)
    c_reach        metres at which a goal is reached, > 0 (unset or 0: the export's, 0.3)
    lidar_yaw      the lidar's heading on the robot, radians in [-2 pi, 2 pi] (0)
    max_invalid    share of beams a scan may lack a reading for, in [0, 1) (0.25)
    queue_goals    true: goals queue up (Fig. 9); false: a new goal replaces them
    goals          [[x, y], ...] queued at start, in the odometry frame
    goal_frame     frame goals and paths must be in (default: the odometry's frame_id)
    lookahead      metres along a path to the carrot (2, the simulator planner's)
    rotate_to_path radians in [0, pi]: a new path whose carrot bears more than this is
                   turned to in place first, with shield_actions spin-stop (pi/4; 0: never)
    rotate_inside_turn  true: turn so also while the carrot lies inside the sharpest
                   forward turn's circle (a path's end beside the robot) (true)
    shield         true: the safety shield (daac.safety) filters every action (false)
    shield_actions with shield: an action set extending the export's whose extra actions
                   only the shield runs (recovery: spin-stop = stop, rotate in place; "")
    scan_topic, odom_topic, goal_topic, path_topic, cmd_vel_topic, status_topic

A parameter out of its range stops the node at start with one error naming it
(:class:`~daac.bridge.NavBridge` checks the bridge's, :func:`rate_param` the rates).
"""

from __future__ import annotations

import sys

from daac.bridge import ODOM_TIMEOUT, SCAN_TIMEOUT, NavBridge
from daac.errors import DaacInputError
from daac.ros._ros1 import import_rospy
from daac.ros.cache import default_navigator
from daac.ros.node_core import Logs, NodeCore, c_reach_param, rate_param
from daac.ros.shielded import bridge_shield
from daac.runtime import Navigator
from daac.runtime.path import LOOKAHEAD, ROTATE_TO_PATH


class Ros1Navigator:
    """Wires a :class:`NodeCore` (the bridge and its callbacks) to rospy subscribers,
    publishers and timers."""

    def __init__(self) -> None:
        rospy = import_rospy()
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry, Path
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        p = lambda name, default: rospy.get_param("~" + name, default)  # noqa: E731
        folder = p("navigator", "") or str(default_navigator())
        self.nav = Navigator.load(folder, backend=p("backend", "auto"))
        scan_topic = p("scan_topic", "/scan")
        bridge = NavBridge(  # it checks the numbers as given: one error naming the parameter
            self.nav,
            scan_timeout=p("scan_timeout", SCAN_TIMEOUT),
            odom_timeout=p("odom_timeout", ODOM_TIMEOUT),
            c_reach=c_reach_param(p("c_reach", None)),
            yaw_offset=p("lidar_yaw", 0.0),
            max_invalid=p("max_invalid", 0.25),
            queue_goals=bool(p("queue_goals", True)),
            scan_field=scan_topic,
            shield=bridge_shield(self.nav, bool(p("shield", False)), str(p("shield_actions", ""))),
            lookahead=p("lookahead", LOOKAHEAD),
            rotate_to_path=p("rotate_to_path", ROTATE_TO_PATH),
            rotate_inside_turn=p("rotate_inside_turn", True),
        )
        for g in p("goals", []) or []:
            bridge.add_goal(g[0], g[1])  # NaN, inf, a string: refused
        cmd_pub = rospy.Publisher(p("cmd_vel_topic", "/cmd_vel"), Twist, queue_size=1)
        status_pub = rospy.Publisher(p("status_topic", "~status"), String, queue_size=20)

        def send(v: float, w: float) -> None:
            t = Twist()
            t.linear.x, t.angular.z = v, w
            cmd_pub.publish(t)

        self.core = core = NodeCore(
            bridge,
            clock=rospy.get_time,
            log=Logs(rospy.loginfo, rospy.logwarn, rospy.logerr),
            send=send,
            status=lambda text: status_pub.publish(String(data=text)),
            goal_frame=p("goal_frame", ""),
        )
        self.bridge = bridge
        rospy.Subscriber(scan_topic, LaserScan, core.on_scan, queue_size=1)
        rospy.Subscriber(p("odom_topic", "/odom"), Odometry, core.on_odom, queue_size=1)
        rospy.Subscriber(p("goal_topic", "/move_base_simple/goal"), PoseStamped, core.on_goal)
        path_topic = p("path_topic", "plan")
        rospy.Subscriber(path_topic, Path, core.on_path, queue_size=1)
        rate = rate_param(p("rate", 1.0 / self.nav.dt), "rate")
        watchdog_rate = rate_param(p("watchdog_rate", 20.0), "watchdog_rate")
        rospy.Timer(rospy.Duration(1.0 / rate), core.on_decide)
        rospy.Timer(rospy.Duration(1.0 / watchdog_rate), core.on_watchdog)
        rospy.on_shutdown(lambda: cmd_pub.publish(Twist()))
        rospy.loginfo(
            f"daac: navigator {folder} ({self.nav.summary()}), "
            f"{rate:g} Hz, scan {scan_topic}, paths {path_topic}, goals queued:"
            f" {len(bridge.goals)}"
        )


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
