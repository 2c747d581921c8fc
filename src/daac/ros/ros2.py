"""The DAAC navigator as a ROS 2 node (rclpy): ``daac-ros2`` or ``python -m daac.ros.ros2``.

The same bridge as the ROS 1 node (:mod:`daac.ros.ros1`), with ROS 2's
names: it subscribes ``scan`` (sensor_msgs/LaserScan, sensor-data QoS),
``odom`` (nav_msgs/Odometry), ``goal_pose`` (geometry_msgs/PoseStamped,
what rviz2's "2D Goal Pose" and Nav2 use) and ``plan`` (nav_msgs/Path, what
Nav2's planner server publishes: followed to its end with a lookahead carrot,
:meth:`daac.bridge.NavBridge.on_path`), and publishes ``cmd_vel``
(geometry_msgs/Twist) every ``dt`` and ``~/status`` (std_msgs/String, JSON
events). Topic names are relative, so a namespace or remapping
(``--ros-args -r scan:=/front/scan``) applies.

Parameters (``--ros-args -p name:=value``, or the launch file
``daac/ros/launch/daac_ros2_launch.py``): navigator, backend, rate,
watchdog_rate, scan_timeout, odom_timeout, c_reach (0: the export's, as an unset
c_reach in ROS 1; below 0 an error in both), lidar_yaw, max_invalid, queue_goals,
goals (flat [x1, y1, x2, y2, ...], since ROS 2 parameters cannot be nested lists),
goal_frame, lookahead (metres along a path to the carrot, 2), rotate_to_path (radians,
pi/4: a new path far off the heading is turned to in place first, with shield_actions
spin-stop; 0: never), rotate_inside_turn (true: also while the carrot lies inside the
sharpest forward turn's circle), and the topic names
(path_topic: ``plan``). A value out of its range (the ROS 1 node's docstring gives the
ranges) stops the node at start with one error naming the parameter.

What it does with each message is :class:`daac.ros.node_core.NodeCore`, the ROS 1
node's too (run under rospy by ``make test-ros``, and on plain objects by
tests/test_ros_node_core.py); this module is only the rclpy glue. That glue is not run
on this project's CI (no rclpy there): tests/test_ros_ros2.py runs where rclpy imports,
and the path subscription has not run under rclpy. docs/ROBOT.md says what was tested
where.
"""

from __future__ import annotations

import sys
from typing import Any

from daac.bridge import ODOM_TIMEOUT, SCAN_TIMEOUT, NavBridge
from daac.errors import DaacInputError
from daac.ros.node_core import Logs, NodeCore, c_reach_param, rate_param
from daac.ros.shielded import bridge_shield
from daac.runtime import Navigator
from daac.runtime.path import LOOKAHEAD, ROTATE_TO_PATH


def make_node(**overrides: Any) -> Any:
    """The rclpy Node (rclpy must be initialised); ``overrides`` set parameters (tests)."""
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry, Path
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import String

    class DaacNavigator(Node):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__(
                "daac_navigator",
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
            )
            d = self.declare_parameter
            folder = d("navigator", "default").value
            if not folder or folder == "default":
                from daac.ros.cache import default_navigator

                folder = str(default_navigator())
            self.nav = Navigator.load(folder, backend=d("backend", "auto").value)
            scan_topic = d("scan_topic", "scan").value
            bridge = NavBridge(  # it checks the numbers: one error naming the parameter
                self.nav,
                scan_timeout=d("scan_timeout", SCAN_TIMEOUT).value,
                odom_timeout=d("odom_timeout", ODOM_TIMEOUT).value,
                c_reach=c_reach_param(d("c_reach", 0.0).value),
                yaw_offset=d("lidar_yaw", 0.0).value,
                max_invalid=d("max_invalid", 0.25).value,
                queue_goals=bool(d("queue_goals", True).value),
                scan_field=scan_topic,
                shield=bridge_shield(
                    self.nav, bool(d("shield", False).value), str(d("shield_actions", "").value)
                ),
                lookahead=d("lookahead", LOOKAHEAD).value,
                rotate_to_path=d("rotate_to_path", ROTATE_TO_PATH).value,
                rotate_inside_turn=d("rotate_inside_turn", True).value,
            )
            flat = list(d("goals", Parameter.Type.DOUBLE_ARRAY).value or [])
            for i in range(0, len(flat) - 1, 2):
                bridge.add_goal(flat[i], flat[i + 1])  # NaN, inf: refused
            self.cmd_pub = self.create_publisher(Twist, d("cmd_vel_topic", "cmd_vel").value, 1)
            status_pub = self.create_publisher(String, d("status_topic", "~/status").value, 20)
            log = self.get_logger()
            self.core = core = NodeCore(
                bridge,
                clock=self.now,
                log=Logs(log.info, log.warning, log.error),
                send=self.send,
                status=lambda text: status_pub.publish(String(data=text)),
                goal_frame=d("goal_frame", "").value,
                say_stops=False,  # as this node always did: only ROS 1 logs "stopped: ..."
            )
            self.bridge = bridge
            self.create_subscription(LaserScan, scan_topic, core.on_scan, qos_profile_sensor_data)
            self.create_subscription(Odometry, d("odom_topic", "odom").value, core.on_odom, 1)
            self.create_subscription(
                PoseStamped, d("goal_topic", "goal_pose").value, core.on_goal, 10
            )
            path_topic = d("path_topic", "plan").value
            self.create_subscription(Path, path_topic, core.on_path, 1)
            rate = rate_param(d("rate", 1.0 / self.nav.dt).value, "rate")
            watchdog_rate = rate_param(d("watchdog_rate", 20.0).value, "watchdog_rate")
            self.create_timer(1.0 / rate, core.on_decide)
            self.create_timer(1.0 / watchdog_rate, core.on_watchdog)
            self.get_logger().info(
                f"daac: navigator {folder} ({self.nav.summary()}), {rate:g} Hz, scan {scan_topic},"
                f" paths {path_topic}"
            )

        def now(self) -> float:
            return float(self.get_clock().now().nanoseconds) * 1e-9

        def send(self, v: float, w: float) -> None:
            t = Twist()
            t.linear.x, t.angular.z = float(v), float(w)
            self.cmd_pub.publish(t)

        def stop(self) -> None:
            self.cmd_pub.publish(Twist())

    return DaacNavigator()


def main(argv: list[str] | None = None) -> int:
    """Run the node until shutdown (Ctrl-C publishes a zero velocity first)."""
    import rclpy

    rclpy.init(args=argv if argv is not None else sys.argv)
    try:
        node = make_node()
    except DaacInputError as exc:
        print(f"daac-ros2: error: {exc}", file=sys.stderr)
        rclpy.shutdown()
        return 2
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.stop()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
