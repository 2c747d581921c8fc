"""ROS 2 launch file: the DAAC navigator node with its parameters.

    ros2 launch daac_ros2_launch.py navigator:=/path/to/export scan:=/scan

daac is a pip package, not an ament one, so the node runs as a process
(``daac-ros2`` from the environment daac is installed in) rather than
through ``launch_ros.actions.Node``; its ROS arguments are the same.
Find this file with ``python -c "import daac.ros, pathlib;
print(pathlib.Path(daac.ros.__file__).parent / 'launch')"``.
"""

from typing import Any

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration

ARGS = {
    "navigator": (
        "default",
        "folder written by `daac export` (default: the shipped default setup, partner-crops)",
    ),
    "backend": ("auto", "auto | numpy | onnxruntime"),
    "scan": ("scan", "sensor_msgs/LaserScan topic"),
    "odom": ("odom", "nav_msgs/Odometry topic"),
    "goal": ("goal_pose", "geometry_msgs/PoseStamped goal topic"),
    "path": ("plan", "nav_msgs/Path topic (a global planner's path, followed to its end)"),
    "lookahead": ("2.0", "metres along a path to the point steered for"),
    "cmd_vel": ("cmd_vel", "geometry_msgs/Twist output topic"),
    "lidar_yaw": (
        "0.0",
        "the lidar's heading on the robot, radians in [-2 pi, 2 pi] (3.1416: facing backwards)",
    ),
    "queue_goals": ("true", "true: successive goals queue up; false: a new goal replaces them"),
}


def generate_launch_description() -> LaunchDescription:
    params = {
        "navigator": "navigator",
        "backend": "backend",
        "scan_topic": "scan",
        "odom_topic": "odom",
        "goal_topic": "goal",
        "path_topic": "path",
        "lookahead": "lookahead",
        "cmd_vel_topic": "cmd_vel",
        "lidar_yaw": "lidar_yaw",
        "queue_goals": "queue_goals",
    }
    cmd: list[Any] = ["daac-ros2", "--ros-args"]
    for name, arg in params.items():
        cmd += ["-p", [f"{name}:=", LaunchConfiguration(arg)]]
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(k, default_value=v, description=doc)
                for k, (v, doc) in ARGS.items()
            ),
            ExecuteProcess(cmd=cmd, output="screen", name="daac_navigator"),
        ]
    )
