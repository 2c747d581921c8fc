"""daac.ros.node_core: what both ROS nodes do with each message, run on plain objects.

The messages are SimpleNamespaces shaped like LaserScan / Odometry / PoseStamped / Path,
the clock a number the test sets, and the publishers and logger lists the test reads;
the bridge and the navigator (the seek export) are the real ones. The rospy glue around
this is run over a real roscore by ``make test-ros``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from daac.bridge import NavBridge, layout_scan
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.ros.node_core import Logs, NodeCore, c_reach_param, rate_param
from daac.runtime import Navigator


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Navigator:
    folder: Path = tmp_path_factory.mktemp("nav") / "seek"
    return Navigator.load(export_navigator(folder, setup_named("seek")), backend="numpy")


def strict(constant: str) -> None:
    """json.loads' hook for NaN / Infinity: strict JSON (rosbridge, JavaScript) has none."""
    raise AssertionError(f"status JSON holds a bare {constant}")


class Node:
    """A fake node: its clock, what it logged, sent and put on the status topic."""

    def __init__(self, nav: Navigator, say_stops: bool = True, goal_frame: str = "") -> None:
        self.t = 0.0
        self.logs: list[tuple[str, str]] = []
        self.sent: list[tuple[float, float]] = []
        self.events: list[dict[str, Any]] = []

        def logger(level: str) -> Any:
            return lambda line: self.logs.append((level, line))

        self.core = NodeCore(
            NavBridge(nav),
            clock=lambda: self.t,
            log=Logs(logger("info"), logger("warning"), logger("error")),
            send=lambda v, w: self.sent.append((v, w)),
            status=lambda text: self.events.append(json.loads(text, parse_constant=strict)),
            goal_frame=goal_frame,
            say_stops=say_stops,
        )

    def kinds(self) -> list[str]:
        return [e["event"] for e in self.events]

    def lines(self, level: str) -> list[str]:
        return [line for lv, line in self.logs if lv == level]


def scan(nav: Navigator, r: float = 1.5, beams: int | None = None) -> SimpleNamespace:
    msg = SimpleNamespace(**layout_scan(nav.lidar, np.full(nav.lidar.beams, r)))
    if beams is not None:  # a narrower lidar: the first ``beams`` of the layout only
        msg.angle_max = msg.angle_min + msg.angle_increment * (beams - 1)
        msg.ranges = msg.ranges[:beams]
    return msg


def odom(x: float, y: float, yaw: float, frame: str = "odom") -> SimpleNamespace:
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    pose = SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0), orientation=q)
    return SimpleNamespace(header=SimpleNamespace(frame_id=frame), pose=SimpleNamespace(pose=pose))


def stamped(x: float, y: float) -> SimpleNamespace:
    return SimpleNamespace(pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0)))


def goal(x: float, y: float, frame: str = "odom") -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(frame_id=frame), pose=stamped(x, y).pose)


def path(points: list[tuple[float, float]], frame: str = "odom") -> SimpleNamespace:
    poses = [stamped(x, y) for x, y in points]
    return SimpleNamespace(header=SimpleNamespace(frame_id=frame), poses=poses)


def test_a_goal_is_driven_to_logged_and_reported_as_reached(nav: Navigator) -> None:
    node = Node(nav)
    core = node.core
    core.on_decide()
    assert node.sent == [(0.0, 0.0)] and node.lines("info") == ["daac: stopped: waiting for scan"]
    core.on_scan(scan(nav))
    core.on_odom(odom(0.0, 0.0, 0.0))
    core.on_goal(goal(3.0, 0.0))
    assert node.events == [{"event": "goal queued", "goal": [3.0, 0.0], "pending": 1}]
    core.on_decide()
    v = node.sent[-1][0]
    assert v > 0.0  # open space, the goal dead ahead: forwards
    drive = node.lines("info")[-1]
    assert drive.startswith("daac: action ") and "lambda" in drive and "d_g 3.00" in drive
    node.t = 0.2
    core.on_scan(scan(nav))
    core.on_odom(odom(2.9, 0.0, 0.0))  # within c_reach
    core.on_decide()
    assert node.sent[-1] == (0.0, 0.0)
    reached = node.events[-1]
    assert reached["event"] == "goal reached" and reached["remaining"] == 0
    assert node.lines("info")[-2:] == [
        "daac: goal [3.0, 0.0] reached, 0 to go",
        "daac: stopped: goal reached",
    ]
    node.t = 0.3
    core.on_scan(scan(nav))
    core.on_decide()  # still stopped, now for want of a goal: said once, on the change
    core.on_decide()
    assert node.lines("info")[-1] == "daac: stopped: no goal"
    assert node.lines("info").count("daac: stopped: no goal") == 1


def test_the_ros2_node_does_not_log_its_stops(nav: Navigator) -> None:
    node = Node(nav, say_stops=False)
    node.core.on_decide()
    node.core.on_decide()
    assert node.sent == [(0.0, 0.0)] * 2 and node.logs == []


def test_frames_holds_and_refusals(nav: Navigator) -> None:
    """A goal before the first odometry is held, then judged by its frame when the odometry
    comes (in arrival order); a goal in another frame is refused and logged as an error."""
    node = Node(nav)
    core = node.core
    core.on_goal(goal(1.0, 2.0, "odom"))
    core.on_goal(goal(4.0, 5.0, "map"))
    assert node.kinds() == ["goal held", "goal held"]
    core.on_odom(odom(0.0, 0.0, 0.0, frame="/odom"))  # a leading / does not count
    assert core.odom_frame == "/odom" and core.pose_frame == "/odom"
    assert node.kinds()[2:] == ["goal queued", "goal refused"]
    assert node.events[3] == {"event": "goal refused", "frame": "map", "expected": "/odom"}
    (err,) = node.lines("error")
    assert "refused" in err
    pinned = Node(nav, goal_frame="map")  # goal_frame set: it, not the odometry's, judges
    pinned.core.on_odom(odom(0.0, 0.0, 0.0))
    pinned.core.on_goal(goal(1.0, 1.0, "map"))
    pinned.core.on_goal(goal(1.0, 1.0, "odom"))
    assert pinned.kinds() == ["goal queued", "goal refused"]


def test_paths_are_followed_cleared_and_a_republished_one_said_once(nav: Navigator) -> None:
    node = Node(nav)
    core = node.core
    core.on_scan(scan(nav))
    core.on_odom(odom(0.0, 0.0, 0.0))
    core.on_path(path([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]))
    accepted = node.events[-1]
    assert accepted["event"] == "path accepted" and accepted["goal"] == [1.0, 1.0]
    core.on_decide()
    assert "carrot (" in node.lines("info")[-1]
    core.on_path(path([]))
    assert node.events[-1] == {"event": "path cleared"}
    core.on_decide()
    assert node.sent[-1] == (0.0, 0.0)
    core.on_path(path([(0.0, 0.0), (0.1, 0.0)]))  # ends within c_reach: reached at once
    core.on_decide()
    assert node.events[-1]["event"] == "goal reached" and node.events[-1]["path"] is True
    for _ in range(3):  # the planner republishes it: ignored, said once
        core.on_path(path([(0.0, 0.0), (0.1, 0.0)]))
    assert node.kinds().count("path ignored") == 1
    assert node.kinds()[-1] == "path ignored"


def test_a_bad_scan_is_refused_and_the_watchdog_stops_once(nav: Navigator) -> None:
    node = Node(nav)
    core = node.core
    core.on_scan(scan(nav))
    core.on_odom(odom(0.0, 0.0, 0.0))
    core.on_goal(goal(3.0, 0.0))
    core.on_decide()
    assert node.sent[-1][0] > 0.0
    node.t = 0.1
    core.on_scan(scan(nav, beams=60))  # covers only part of the 270 degrees
    assert node.kinds()[-1] == "scan refused" and node.events[-1]["time"] == 0.1
    assert "scan refused" in node.lines("error")[-1]
    core.on_watchdog()  # the last good scan is 0.1 s old: fine
    assert node.sent[-1][0] > 0.0
    node.t = 0.5
    core.on_odom(odom(0.0, 0.0, 0.0))
    sent = len(node.sent)
    core.on_watchdog()
    core.on_watchdog()  # stopped already: nothing more is sent
    assert node.sent[sent:] == [(0.0, 0.0)]
    assert node.events[-1] == {"event": "watchdog", "reason": "stale scan", "time": 0.5}
    assert node.lines("warning") == ["daac: watchdog: stale scan, velocity zeroed"]
    core.on_decide()  # the decision timer stops too, without a second watchdog event
    assert node.sent[-1] == (0.0, 0.0) and node.kinds().count("watchdog") == 1


def heading_east(nav: Navigator, *, driving: bool = False) -> tuple[Node, NodeCore]:
    """A node with a fresh scan, the pose at the origin and a goal 3 m ahead; ``driving``:
    after one decision, which drives."""
    node = Node(nav)
    core = node.core
    core.on_scan(scan(nav))
    core.on_odom(odom(0.0, 0.0, 0.0))
    core.on_goal(goal(3.0, 0.0))
    if driving:
        core.on_decide()
        assert node.sent[-1][0] > 0.0
    return node, core


def test_a_goal_at_inf_is_refused_and_the_robot_drives_on_to_the_one_before(nav: Navigator) -> None:
    """Before, the inf goal was queued: once it was next, every decision raised, nothing was
    published and the robot kept its 0.4 m/s (the watchdog saw fresh scans)."""
    node, core = heading_east(nav)
    for x in (math.inf, 1e39, math.nan):
        core.on_goal(goal(x, 0.0))
        refused = node.events[-1]
        assert refused["event"] == "goal refused" and refused["error"].startswith("goal: x is ")
        assert node.lines("error")[-1].startswith("daac: goal refused: goal: x is ")
    assert list(core.bridge.goals) == [(3.0, 0.0)]
    core.on_decide()
    assert node.sent[-1][0] > 0.0 and node.kinds().count("goal reached") == 0


def test_a_refused_decision_publishes_a_stop_said_once(
    nav: Navigator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before, the DaacInputError left on_decide: the last velocity stayed on."""
    node, core = heading_east(nav, driving=True)
    real = core.bridge.decide

    def refuse(now: float) -> Any:
        raise DaacInputError("scan or goal holds NaN or inf", field="scan/goal")

    monkeypatch.setattr(core.bridge, "decide", refuse)
    core.on_decide()
    core.on_decide()
    assert node.sent[-2:] == [(0.0, 0.0)] * 2
    assert node.events[-1] == {
        "event": "decision refused",
        "error": "scan/goal: scan or goal holds NaN or inf",
        "time": 0.0,
    }
    assert node.kinds().count("decision refused") == 1
    assert node.lines("error") == [
        "daac: decision refused, velocity zeroed: scan/goal: scan or goal holds NaN or inf"
    ]
    monkeypatch.setattr(core.bridge, "decide", real)
    core.on_decide()  # decides again: drives, and a later refusal is said anew
    assert node.sent[-1][0] > 0.0
    monkeypatch.setattr(core.bridge, "decide", refuse)
    core.on_decide()
    assert node.sent[-1] == (0.0, 0.0) and node.kinds().count("decision refused") == 2


def test_any_other_exception_in_a_decision_stops_the_robot_first(
    nav: Navigator, monkeypatch: pytest.MonkeyPatch
) -> None:
    node, core = heading_east(nav, driving=True)

    def crash(now: float) -> Any:
        raise RuntimeError("onnxruntime failed")

    monkeypatch.setattr(core.bridge, "decide", crash)
    with pytest.raises(RuntimeError, match="onnxruntime"):
        core.on_decide()
    assert node.sent[-1] == (0.0, 0.0) and core.last.reason == "decision failed"


def test_a_nan_pose_is_refused_and_the_watchdog_stops_the_robot(nav: Navigator) -> None:
    """Before, a NaN odometry pose had the goal at (3, 0) "reached" at once and dropped, and
    the status topic got '"distance": NaN', which strict JSON parsers refuse."""
    node, core = heading_east(nav)
    node.t = 0.1
    core.on_odom(odom(math.nan, 0.0, 0.0))
    assert node.events[-1] == {
        "event": "odom refused",
        "error": node.events[-1]["error"],
        "time": 0.1,
    }
    assert node.events[-1]["error"].startswith("odom: x is nan (expected finite x, y in metres")
    assert node.lines("error")[-1].startswith("daac: odometry refused: odom: x is nan")
    core.on_scan(scan(nav))
    core.on_decide()
    assert node.sent[-1][0] > 0.0 and list(core.bridge.goals) == [(3.0, 0.0)]
    node.t = 0.5
    core.on_scan(scan(nav))
    core.on_odom(odom(0.0, 0.0, math.nan))  # a NaN quaternion: its yaw is refused too
    core.on_watchdog()
    assert node.sent[-1] == (0.0, 0.0)
    assert node.events[-1] == {"event": "watchdog", "reason": "stale odom", "time": 0.5}


def test_status_events_are_strict_json(nav: Navigator) -> None:
    texts: list[str] = []
    core = NodeCore(
        NavBridge(nav),
        clock=lambda: 0.0,
        log=Logs(print, print, print),
        send=lambda v, w: None,
        status=texts.append,
    )
    core.status({"event": "x", "goal": [math.nan, 1.0], "time": math.inf, "d": np.float32(2)})
    assert texts == ['{"event": "x", "goal": [null, 1.0], "time": null, "d": 2.0}']


def test_a_clock_that_is_not_finite_stops_the_robot(nav: Navigator) -> None:
    """Before, a NaN time kept the scan and odometry fresh: the watchdog never fired."""
    node, core = heading_east(nav, driving=True)
    node.t = math.nan
    core.on_watchdog()
    core.on_watchdog()
    assert node.sent[-1] == (0.0, 0.0) and core.last.reason == "decision refused"
    refused = node.events[-1]
    assert refused["event"] == "decision refused" and refused["time"] is None
    assert refused["error"].startswith("now: nan (expected a finite time in seconds")
    core.on_scan(scan(nav))  # the scan and odometry are refused too, not taken as fresh
    core.on_odom(odom(0.0, 0.0, 0.0))
    assert node.kinds()[-2:] == ["scan refused", "odom refused"]
    core.on_decide()
    assert node.sent[-1] == (0.0, 0.0) and node.kinds().count("decision refused") == 1


def test_both_nodes_read_c_reach_and_the_rates_by_one_rule(nav: Navigator) -> None:
    """ROS 2 took c_reach <= 0 as the export's, ROS 1 passed it on (a goal never reached):
    now unset or 0 is the export's in both, and below 0 (or NaN) one error naming it."""
    for unset in (None, 0, 0.0):
        assert NavBridge(nav, c_reach=c_reach_param(unset)).c_reach == nav.task["c_reach"]
    assert NavBridge(nav, c_reach=c_reach_param(0.5)).c_reach == 0.5
    for bad in (-1.0, math.nan, math.inf, "0.3"):
        with pytest.raises(DaacInputError, match=r"^c_reach: "):
            NavBridge(nav, c_reach=c_reach_param(bad))
    assert rate_param(5, "rate") == 5.0
    for bad in (0.0, -20.0, math.nan, math.inf, "20"):
        with pytest.raises(DaacInputError) as err:
            rate_param(bad, "watchdog_rate")
        assert str(err.value) == f"watchdog_rate: {bad!r} (expected a number > 0 (per second))"
