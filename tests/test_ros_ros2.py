"""The ROS 2 node's thin rclpy layer (runs only where rclpy imports; skipped on this CI).

Two nodes in one process: the DAAC node, and a test node that plays the robot
(scan, odom, a goal) and listens to cmd_vel and the status topic.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")  # ROS 2 is not installable on the project's CI

from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from daac.ros.ros2 import make_node  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def navigator_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from daac.eval.export import export_navigator
    from daac.eval.factory import setup_named

    return export_navigator(tmp_path_factory.mktemp("nav") / "seek", setup_named("seek"))


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.shutdown()


def _scan(fov_deg: float = 270.0, n: int = 271, r: float = 1.5) -> LaserScan:
    m = LaserScan()
    m.header.frame_id = "base_scan"
    m.angle_min, m.angle_max = -math.radians(fov_deg / 2), math.radians(fov_deg / 2)
    m.angle_increment = math.radians(fov_deg) / (n - 1)
    m.range_min, m.range_max, m.ranges = 0.1, 4.0, [r] * n
    return m


def test_drives_stops_on_stale_scan_and_refuses_bad_scans(ros: None, navigator_dir: Path) -> None:
    nav = make_node(navigator=str(navigator_dir))
    peer = rclpy.create_node("daac_test_peer")
    cmds: list[tuple[float, float, float]] = []
    status: list[dict[str, Any]] = []
    peer.create_subscription(
        Twist, "cmd_vel", lambda m: cmds.append((time.monotonic(), m.linear.x, m.angular.z)), 10
    )
    peer.create_subscription(
        String, "daac_navigator/status", lambda m: status.append(json.loads(m.data)), 10
    )
    scan_pub = peer.create_publisher(LaserScan, "scan", rclpy.qos.qos_profile_sensor_data)
    odom_pub = peer.create_publisher(Odometry, "odom", 1)
    goal_pub = peer.create_publisher(PoseStamped, "goal_pose", 10)
    ex = SingleThreadedExecutor()
    ex.add_node(nav)
    ex.add_node(peer)

    def run(seconds: float, scans: bool = True) -> None:
        end = time.monotonic() + seconds
        next_pub = 0.0
        while time.monotonic() < end:
            if time.monotonic() >= next_pub:
                if scans:
                    scan_pub.publish(_scan())
                o = Odometry()
                o.header.frame_id = "odom"
                o.pose.pose.orientation.w = 1.0
                odom_pub.publish(o)
                next_pub = time.monotonic() + 0.1
            ex.spin_once(timeout_sec=0.01)

    run(1.0)
    g = PoseStamped()
    g.header.frame_id = "odom"
    g.pose.position.x, g.pose.position.y = 3.0, 0.5
    goal_pub.publish(g)
    run(2.0)
    assert any(v != 0.0 for _, v, _ in cmds), "no motion after a goal"
    scan_pub.publish(_scan(fov_deg=180.0, n=181))  # cannot cover 270 deg
    run(1.0)
    assert any(e["event"] == "scan refused" for e in status)
    t_last = time.monotonic()
    run(1.5, scans=False)
    zero = [t for t, v, w in cmds if t > t_last and v == 0.0 and w == 0.0]
    assert zero and zero[0] - t_last <= 0.5
    assert any(e["event"] == "watchdog" for e in status)
    nav.destroy_node()
    peer.destroy_node()
