"""daac.bridge: the robot-side inputs a user or a driver sets, refused with one clear error.

A lidar's heading, the share of invalid beams, the bridge's timeouts and c_reach, the
clock's times, goals and odometry poses: each NaN, inf or out-of-range value here once
passed and made the robot blind, turned its watchdog off or dropped its goal.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from daac.bridge import NavBridge, ScanAdapter, layout_scan
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.runtime import LidarLayout, Navigator

LAYOUT = LidarLayout(108, -math.radians(135), math.radians(270 / 107), 0.06, 2.0)


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Navigator:
    folder = tmp_path_factory.mktemp("nav") / "seek"
    return Navigator.load(export_navigator(folder, setup_named("seek")), backend="numpy")


@pytest.mark.parametrize("yaw", [math.nan, math.inf, -math.inf])
def test_a_non_finite_lidar_yaw_is_refused_not_read_as_free_space(yaw: float) -> None:
    """Before, every beam read d_l (2 m): the obstacle 0.5 m ahead was gone."""
    with pytest.raises(DaacInputError, match=r"^lidar_yaw: .*finite number of radians"):
        ScanAdapter(LAYOUT, yaw_offset=yaw)


def test_a_lidar_yaw_in_degrees_is_refused_with_its_radians() -> None:
    """Before, 180 was taken as 180 rad: the obstacle moved some 50 degrees aside."""
    with pytest.raises(DaacInputError) as err:
        ScanAdapter(LAYOUT, yaw_offset=180.0)
    assert err.value.field == "lidar_yaw"
    assert str(err.value) == (
        "lidar_yaw: 180 rad is outside [-2 pi, 2 pi] (expected radians; degrees? 180 deg is"
        " 3.1416 rad (pi: a lidar facing backwards))"
    )
    for ok in (6.2832, -2 * math.pi, 3):  # a rounded 2 pi; an int, as rosparam may give
        assert ScanAdapter(LAYOUT, yaw_offset=ok).yaw_offset == float(ok)


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1.0, 5.0, -0.1, "0.25", True, None])
def test_max_invalid_outside_0_1_is_refused(bad: object) -> None:
    """Before, NaN or 5 took a scan with 100 of its 108 beams NaN, the gaps filled in."""
    with pytest.raises(DaacInputError, match=r"^max_invalid: .*expected a share in \[0, 1\)"):
        ScanAdapter(LAYOUT, max_invalid=bad)  # type: ignore[arg-type]


def test_max_invalid_0_refuses_any_beam_without_a_reading() -> None:
    """0 is in the range: the strictest setting, not a mistake."""
    ranges = np.full(108, 1.5)
    ok = SimpleNamespace(**layout_scan(LAYOUT, ranges))
    assert (ScanAdapter(LAYOUT, max_invalid=0).convert(ok) == 1.5).all()
    ranges[3] = math.nan
    with pytest.raises(DaacInputError, match="at most 0% of the beams"):
        ScanAdapter(LAYOUT, max_invalid=0).convert(SimpleNamespace(**layout_scan(LAYOUT, ranges)))


def test_the_bridge_passes_lidar_yaw_and_max_invalid_to_its_adapter(nav: Navigator) -> None:
    with pytest.raises(DaacInputError, match=r"^lidar_yaw: "):
        NavBridge(nav, yaw_offset=math.nan)  # type: ignore[arg-type]
    with pytest.raises(DaacInputError, match=r"^max_invalid: "):
        NavBridge(nav, max_invalid=math.nan)  # type: ignore[arg-type]


def fed(nav: Navigator, **kw: object) -> NavBridge:
    """A bridge with a scan of open space and the robot at the origin, both at t = 0."""
    bridge = NavBridge(nav, **kw)  # type: ignore[arg-type]
    bridge.on_scan(SimpleNamespace(**layout_scan(nav.lidar, np.full(nav.lidar.beams, 1.5))), 0.0)
    bridge.on_odom(0.0, 0.0, 0.0, 0.0)
    return bridge


@pytest.mark.parametrize("name", ["scan_timeout", "odom_timeout"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, 0.0, -1.0, "0.35", True])
def test_a_timeout_that_would_turn_the_watchdog_off_is_refused(
    nav: Navigator, name: str, bad: object
) -> None:
    """Before, NaN or inf drove on 100 s after the last scan and odometry."""
    with pytest.raises(DaacInputError) as err:
        NavBridge(nav, **{name: bad})  # type: ignore[arg-type]
    assert str(err.value) == f"{name}: {bad!r} (expected a number > 0 (s))"
    assert fed(nav, **{name: 1}).decide(100.0).reason.startswith("stale")  # an int is fine


@pytest.mark.parametrize("bad", [math.nan, math.inf, 0.0, -1.0, "0.3"])
def test_c_reach_must_be_a_distance_above_0(nav: Navigator, bad: object) -> None:
    """Before, NaN had every goal reached at once and -1 none ever."""
    with pytest.raises(DaacInputError, match=r"^c_reach: .*expected a number > 0 \(m\), or none"):
        NavBridge(nav, c_reach=bad)  # type: ignore[arg-type]
    assert NavBridge(nav).c_reach == nav.task["c_reach"]
    assert NavBridge(nav, c_reach=1).c_reach == 1.0


def test_a_time_that_is_not_finite_is_refused_and_keeps_the_watchdog_on(nav: Navigator) -> None:
    """Before, NaN times on the scan and odometry kept them fresh for ever: "drive" at
    t = 1000 s. A NaN scan time refuses the scan (counted), a NaN odometry time the pose."""
    bridge = fed(nav)
    bridge.add_goal(3.0, 0.0)
    with pytest.raises(DaacInputError, match=r"^now: nan \(expected a finite time in seconds"):
        bridge.on_odom(0.0, 0.0, 0.0, math.nan)
    with pytest.raises(DaacInputError, match=r"^now: inf"):
        bridge.on_scan(SimpleNamespace(**layout_scan(nav.lidar, np.full(108, 1.5))), math.inf)
    assert bridge.refused_scans == 1 and bridge.scan_time == 0.0 and bridge.odom_time == 0.0
    assert bridge.decide(1000.0).reason == "stale scan"
    with pytest.raises(DaacInputError, match=r"^now: nan"):
        bridge.stale(math.nan)
    with pytest.raises(DaacInputError, match=r"^now: nan"):
        bridge.decide(math.nan)


BAD_POINTS = [(math.nan, 0.0), (math.inf, 0.0), (0.0, -math.inf), (1e39, 0.0), ("3", 0.0)]


@pytest.mark.parametrize(("x", "y"), BAD_POINTS)
def test_a_goal_that_is_not_finite_or_past_float32_is_refused(
    nav: Navigator, x: object, y: object
) -> None:
    """Before, inf and 1e39 were queued and had every decision refused (the last velocity
    stayed on); NaN was "reached" at once."""
    bridge = fed(nav)
    bridge.add_goal(3.0, 0.0)
    with pytest.raises(DaacInputError, match=r"^goal: [xy] is .*expected finite x, y in metres"):
        bridge.add_goal(x, y)  # type: ignore[arg-type]
    reply = bridge.on_goal(x, y, "odom", "odom")  # type: ignore[arg-type]
    assert reply.refused and reply.log.startswith("daac: goal refused: goal: ")
    assert reply.event == {
        "event": "goal refused",
        "error": reply.log[len("daac: goal refused: ") :],
    }
    early = NavBridge(nav).on_goal(x, y, "odom", "")  # type: ignore[arg-type]
    assert early.refused  # not held until the first odometry: refused in any frame
    assert list(bridge.goals) == [(3.0, 0.0)]  # the goal before is kept
    cmd = bridge.decide(0.1)
    assert cmd.reason == "drive" and cmd.v > 0


def test_a_goal_at_the_edge_of_float32_is_queued(nav: Navigator) -> None:
    bridge = fed(nav)
    big = float(np.finfo(np.float32).max)
    assert not bridge.on_goal(big, -big, "odom", "odom").refused
    assert not bridge.on_goal(np.int64(2), np.float32(1.0), "", "").refused
    assert list(bridge.goals) == [(big, -big), (2.0, 1.0)]


@pytest.mark.parametrize(("x", "y"), BAD_POINTS[:-1])
def test_a_path_point_past_float32_is_refused(nav: Navigator, x: float, y: float) -> None:
    """Before, a point at 1e39 (finite in float64) had densify raise a bare ValueError."""
    reply = fed(nav).on_path([(0.0, 0.0), (x, y)], "odom", "odom")
    assert reply.refused and reply.event["event"] == "path refused"
    assert "expected finite x, y in metres, within float32's range" in reply.event["error"]


@pytest.mark.parametrize(
    "pose", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, math.nan), (1e39, 0.0, 0.0)]
)
def test_a_pose_that_is_not_finite_is_refused_and_the_previous_one_kept(
    nav: Navigator, pose: tuple[float, float, float]
) -> None:
    """Before, a NaN pose had the real goal at (3, 0) counted as reached and dropped."""
    bridge = fed(nav)
    bridge.add_goal(3.0, 0.0)
    with pytest.raises(DaacInputError, match=r"^odom: (x|y|yaw) is "):
        bridge.on_odom(*pose, 0.1)
    assert bridge.pose == (0.0, 0.0, 0.0) and bridge.odom_time == 0.0
    assert bridge.decide(0.2).reason == "drive" and list(bridge.goals) == [(3.0, 0.0)]
    assert bridge.decide(1.0).reason == "stale scan"
    bridge.on_scan(SimpleNamespace(**layout_scan(nav.lidar, np.full(108, 1.5))), 1.0)
    assert bridge.decide(1.0).reason == "stale odom"  # odometry that stays bad stops the robot
