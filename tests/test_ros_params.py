"""The ROS nodes' parameters, read by the real node code over fake rospy / rclpy modules.

Only the parameter server, publishers, subscribers and timers are faked (and the message
classes), so this runs without ROS: both nodes must hand every number to the bridge as
given (one DaacInputError naming the parameter, not a ValueError from float("abc") or a
ZeroDivisionError) and read ``c_reach`` by one rule (unset or 0: the export's).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import pytest

from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.runtime import Navigator

MESSAGES = {
    "geometry_msgs.msg": ("PoseStamped", "Twist"),
    "nav_msgs.msg": ("Odometry", "Path"),
    "sensor_msgs.msg": ("LaserScan",),
    "std_msgs.msg": ("String",),
}


class Msg:
    """Any message class: takes keyword fields."""

    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)


def _module(name: str, **attrs: Any) -> ModuleType:
    mod = ModuleType(name)
    mod.__dict__.update(attrs)
    return mod


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_navigator(tmp_path_factory.mktemp("nav") / "seek", setup_named("seek"))


@pytest.fixture
def messages(monkeypatch: pytest.MonkeyPatch) -> None:
    for name, classes in MESSAGES.items():
        monkeypatch.setitem(sys.modules, name, _module(name, **dict.fromkeys(classes, Msg)))


def ros1_node(monkeypatch: pytest.MonkeyPatch, folder: Path, **params: Any) -> Any:
    """``daac.ros.ros1.Ros1Navigator`` with ``params`` on a fake parameter server."""
    import daac.ros.ros1 as ros1

    params = {"navigator": str(folder), "backend": "numpy", **params}
    rospy = SimpleNamespace(
        get_param=lambda name, default: params.get(name.lstrip("~"), default),
        Publisher=lambda *a, **k: SimpleNamespace(publish=lambda msg: None),
        Subscriber=lambda *a, **k: None,
        Timer=lambda *a, **k: None,
        Duration=float,
        on_shutdown=lambda f: None,
        get_time=lambda: 0.0,
        loginfo=print,
        logwarn=print,
        logerr=print,
    )
    monkeypatch.setattr(ros1, "import_rospy", lambda: rospy)
    return ros1.Ros1Navigator()


def ros2_node(monkeypatch: pytest.MonkeyPatch, folder: Path, **params: Any) -> Any:
    """``daac.ros.ros2.make_node(**params)`` over a fake rclpy."""
    from daac.ros.ros2 import make_node

    class Parameter:
        Type = SimpleNamespace(DOUBLE_ARRAY="DOUBLE_ARRAY")

        def __init__(self, name: str, value: Any) -> None:
            self.name, self.value = name, value

    class Node:
        def __init__(self, name: str, parameter_overrides: list[Parameter]) -> None:
            self._given = {p.name: p.value for p in parameter_overrides}

        def declare_parameter(self, name: str, default: Any) -> SimpleNamespace:
            typed = default in vars(Parameter.Type).values()  # declared by type: no value
            return SimpleNamespace(value=self._given.get(name, None if typed else default))

        def create_publisher(self, *a: Any) -> SimpleNamespace:
            return SimpleNamespace(publish=lambda msg: None)

        def create_subscription(self, *a: Any) -> None:
            return None

        def create_timer(self, *a: Any) -> None:
            return None

        def get_logger(self) -> SimpleNamespace:
            return SimpleNamespace(info=print, warning=print, error=print)

    fakes = {
        "rclpy": _module("rclpy"),
        "rclpy.node": _module("rclpy.node", Node=Node),
        "rclpy.parameter": _module("rclpy.parameter", Parameter=Parameter),
        "rclpy.qos": _module("rclpy.qos", qos_profile_sensor_data=None),
    }
    for name, mod in fakes.items():
        monkeypatch.setitem(sys.modules, name, mod)
    return make_node(navigator=str(folder), backend="numpy", **params)


NODES = {"ros1": ros1_node, "ros2": ros2_node}


@pytest.mark.parametrize("ros", NODES)
def test_the_defaults_start_both_nodes(
    ros: str, messages: None, monkeypatch: pytest.MonkeyPatch, folder: Path
) -> None:
    node = NODES[ros](monkeypatch, folder)
    nav = Navigator.load(folder, backend="numpy")
    assert node.bridge.c_reach == nav.task["c_reach"]
    assert (node.bridge.scan_timeout, node.bridge.adapter.yaw_offset) == (0.35, 0.0)


@pytest.mark.parametrize("ros", NODES)
def test_c_reach_0_is_the_exports_and_below_0_an_error_in_both_nodes(
    ros: str, messages: None, monkeypatch: pytest.MonkeyPatch, folder: Path
) -> None:
    """Before, ROS 2 took -1 as the export's and ROS 1 drove on with -1 (never arrived)."""
    node = NODES[ros](monkeypatch, folder, c_reach=0.0)
    assert node.bridge.c_reach == Navigator.load(folder, backend="numpy").task["c_reach"]
    assert NODES[ros](monkeypatch, folder, c_reach=0.5).bridge.c_reach == 0.5
    for bad in (-1.0, math.nan):
        with pytest.raises(DaacInputError, match=r"^c_reach: "):
            NODES[ros](monkeypatch, folder, c_reach=bad)


BAD = [
    ("lidar_yaw", 180.0, r"^lidar_yaw: 180 rad is outside \[-2 pi, 2 pi\] \(expected radians"),
    ("lidar_yaw", math.nan, r"^lidar_yaw: nan"),
    ("scan_timeout", math.inf, r"^scan_timeout: inf \(expected a number > 0 \(s\)\)"),
    ("odom_timeout", math.nan, r"^odom_timeout: nan"),
    ("max_invalid", 1.0, r"^max_invalid: 1.0 \(expected a share in \[0, 1\)"),
    ("watchdog_rate", 0.0, r"^watchdog_rate: 0.0 \(expected a number > 0 \(per second\)\)"),
    ("rate", math.nan, r"^rate: nan"),
]


@pytest.mark.parametrize("ros", NODES)
@pytest.mark.parametrize(("name", "value", "error"), BAD)
def test_a_parameter_out_of_range_is_one_error_naming_it(
    ros: str,
    name: str,
    value: float,
    error: str,
    messages: None,
    monkeypatch: pytest.MonkeyPatch,
    folder: Path,
) -> None:
    with pytest.raises(DaacInputError, match=error):
        NODES[ros](monkeypatch, folder, **{name: value})


def test_ros1_parameters_as_text_are_refused_not_a_traceback(
    messages: None, monkeypatch: pytest.MonkeyPatch, folder: Path
) -> None:
    """rosparam gives _scan_timeout:=abc as a string: float() raised a bare ValueError."""
    with pytest.raises(DaacInputError, match=r"^scan_timeout: 'abc' \(expected a number > 0"):
        ros1_node(monkeypatch, folder, scan_timeout="abc")
    with pytest.raises(DaacInputError, match=r"^goal: x is 'a', not a number"):
        ros1_node(monkeypatch, folder, goals=[[1, 2], ["a", 0]])


@pytest.mark.parametrize(
    ("ros", "goals"), [("ros1", [[1, 2], [math.inf, 0]]), ("ros2", [1.0, 2.0, 1e39, 0.0])]
)
def test_a_start_goal_that_is_not_finite_is_refused(
    ros: str, goals: list[Any], messages: None, monkeypatch: pytest.MonkeyPatch, folder: Path
) -> None:
    """Before, it was queued and, once next, had every decision refused."""
    with pytest.raises(DaacInputError, match=r"^goal: x is "):
        NODES[ros](monkeypatch, folder, goals=goals)
    ok = [[1, 2], [3, 4]] if ros == "ros1" else [1.0, 2.0, 3.0, 4.0]
    assert list(NODES[ros](monkeypatch, folder, goals=ok).bridge.goals) == [(1, 2), (3, 4)]
