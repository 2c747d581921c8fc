"""The daac simulator as a ROS 1 robot: ``python -m daac.ros.sim_node``.

Publishes ``~scan_topic`` (sensor_msgs/LaserScan, /scan, frame ``base_scan``)
and ``~odom_topic`` (nav_msgs/Odometry, /odom, frame ``odom`` -> ``base_link``)
of a scenario's robot, which integrates the latest ``~cmd_vel_topic``
(geometry_msgs/Twist, /cmd_vel) in real time; ``~state`` (std_msgs/String,
JSON) tells the pose, collision and path length, for tests and logs.

Private parameters: scenario (open-corner), episode (0), seed (0), noise
(lidar noise std override, metres), rate (physics steps per second, 20),
scan_rate (10), odom_rate (20), publish_goals (false: else the episode's goals
go to /move_base_simple/goal once a subscriber is there), and the topic names.

``lockstep`` (false): instead of integrating in real time, the world advances
exactly ``step_dt`` (0.2 s, the decision period) on each moving /cmd_vel, then
draws and publishes the next scan and odometry at once (a stop command holds the
world still; the timers republish the last scan and odometry without drawing
new noise). Like Gazebo's lockstep, it makes a ROS run repeat ``daac eval``'s
decision loop step for step, so an arrival test checks the plumbing, not the
luck of timer jitter.
"""

from __future__ import annotations

import json
import math
import sys
import threading
from typing import Any

from daac.ros._ros1 import import_rospy
from daac.ros.sim_robot import SimRobot


def main(argv: list[str] | None = None) -> int:
    """Run the simulated robot until shutdown."""
    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import String

    rospy.init_node("daac_sim", argv=argv if argv is not None else sys.argv)
    p = lambda name, default: rospy.get_param("~" + name, default)  # noqa: E731
    noise = p("noise", None)
    robot = SimRobot(
        str(p("scenario", "open-corner")),
        episode=int(p("episode", 0)),
        seed=int(p("seed", 0)),
        noise_std=None if noise is None else float(noise),
    )
    lock = threading.Lock()
    cmd = [0.0, 0.0]
    scan_pub = rospy.Publisher(p("scan_topic", "/scan"), LaserScan, queue_size=1)
    odom_pub = rospy.Publisher(p("odom_topic", "/odom"), Odometry, queue_size=1)
    state_pub = rospy.Publisher("~state", String, queue_size=1)
    goal_pub = rospy.Publisher(
        p("goal_topic", "/move_base_simple/goal"), PoseStamped, queue_size=10
    )

    lockstep = bool(p("lockstep", False))
    step_dt = float(p("step_dt", 0.2))
    last_scan = [robot.scan()] if lockstep else []  # lockstep: the scan of the current step

    def on_cmd(msg: Any) -> None:
        with lock:
            cmd[0], cmd[1] = msg.linear.x, msg.angular.z
            if not lockstep or (cmd[0] == 0.0 and cmd[1] == 0.0):
                return
            robot.step(cmd[0], cmd[1], step_dt)
            last_scan[0] = robot.scan()
        publish_scan(None)
        publish_odom(None)

    period = 1.0 / float(p("rate", 20.0))

    def physics(e: Any) -> None:
        # integrate the time that really passed (a late timer on a busy CPU still moves right)
        dt = period if e.last_real is None else (e.current_real - e.last_real).to_sec()
        with lock:
            robot.step(cmd[0], cmd[1], min(max(dt, 0.0), 0.25))

    def publish_scan(_e: Any) -> None:
        with lock:
            s = last_scan[0] if lockstep else robot.scan()
        m = LaserScan()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id = "base_scan"
        m.angle_min, m.angle_max, m.angle_increment = (
            s["angle_min"],
            s["angle_max"],
            s["angle_increment"],
        )
        m.range_min, m.range_max, m.ranges = s["range_min"], s["range_max"], s["ranges"]
        scan_pub.publish(m)

    def publish_odom(_e: Any) -> None:
        with lock:
            x, y, yaw = robot.pose
            v, w = (0.0, 0.0) if robot.collided else tuple(cmd)
            state = {
                "pose": [x, y, yaw],
                "collided": robot.collided,
                "path_length": robot.path_length,
                "min_clearance": robot.min_clearance,
                "time": robot.time,
                "cmd": [v, w],
            }
        m = Odometry()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id, m.child_frame_id = "odom", "base_link"
        m.pose.pose.position.x, m.pose.pose.position.y = x, y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
        odom_pub.publish(m)
        state_pub.publish(String(data=json.dumps(state)))

    def guarded(fn: Any) -> Any:
        def run(e: Any) -> None:
            try:
                fn(e)
            except rospy.ROSException:
                if not rospy.is_shutdown():  # publishing while shutting down is fine
                    raise

        return run

    rospy.Subscriber(p("cmd_vel_topic", "/cmd_vel"), Twist, guarded(on_cmd), queue_size=1)
    if not lockstep:
        rospy.Timer(rospy.Duration(period), guarded(physics))
    rospy.Timer(rospy.Duration(1.0 / float(p("scan_rate", 10.0))), guarded(publish_scan))
    rospy.Timer(rospy.Duration(1.0 / float(p("odom_rate", 20.0))), guarded(publish_odom))
    rospy.loginfo(f"daac sim: {robot.scenario.name}, goals {robot.goals}")
    if bool(p("publish_goals", False)):
        while goal_pub.get_num_connections() == 0 and not rospy.is_shutdown():
            rospy.sleep(0.1)
        for gx, gy in robot.goals:
            g = PoseStamped()
            g.header.frame_id = "odom"
            g.header.stamp = rospy.Time.now()
            g.pose.position.x, g.pose.position.y, g.pose.orientation.w = gx, gy, 1.0
            goal_pub.publish(g)
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
