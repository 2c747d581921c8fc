"""The ROS-agnostic robot bridge: LaserScan -> network layout, pose + goal -> (d_g, phi_g),
action -> velocity, a watchdog and successive goals. Torch-free; no ROS import.

The ROS 1 and ROS 2 nodes (``daac.ros``) are thin layers over :class:`NavBridge`.
"""

from daac.bridge.core import (
    ODOM_TIMEOUT,
    SCAN_TIMEOUT,
    ActionFilter,
    Command,
    GoalReply,
    NavBridge,
    goal_polar,
    yaw_from_quaternion,
)
from daac.bridge.scan import LaserScanLike, ScanAdapter, layout_scan

__all__ = [
    "ODOM_TIMEOUT",
    "SCAN_TIMEOUT",
    "ActionFilter",
    "Command",
    "GoalReply",
    "LaserScanLike",
    "NavBridge",
    "ScanAdapter",
    "goal_polar",
    "layout_scan",
    "yaw_from_quaternion",
]
