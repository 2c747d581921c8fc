"""daac.bridge: LaserScan resampling, goal geometry, watchdog, successive goals (no ROS)."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from daac.bridge import NavBridge, ScanAdapter, goal_polar, layout_scan, yaw_from_quaternion
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.ros.sim_robot import SimRobot
from daac.runtime import LidarLayout, Navigator

LAYOUT = LidarLayout(108, -math.radians(135), math.radians(270 / 107), 0.06, 2.0)


def scan_msg(angle_min: float, inc: float, ranges: np.ndarray, rmin=0.12, rmax=3.5):
    n = len(ranges)
    return SimpleNamespace(
        angle_min=angle_min,
        angle_max=angle_min + inc * (n - 1),
        angle_increment=inc,
        range_min=rmin,
        range_max=rmax,
        ranges=list(map(float, ranges)),
    )


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Navigator:
    folder = tmp_path_factory.mktemp("nav") / "seek"
    return Navigator.load(export_navigator(folder, setup_named("seek")))


def test_own_layout_is_identity() -> None:
    r = np.random.default_rng(0).uniform(0.06, 2.0, 108)
    out = ScanAdapter(LAYOUT).convert(SimpleNamespace(**layout_scan(LAYOUT, r)))
    np.testing.assert_allclose(out, r.astype(np.float32))


def test_dense_360_lidar_keeps_a_thin_obstacle() -> None:
    # an LDS-01-like lidar: 360 beams from 0 to 359 deg, 1 deg apart
    ranges = np.full(360, np.inf)
    ranges[37] = 0.5  # a thin pole at 37 deg (left of ahead), seen by one lidar beam only
    ranges[360 - 90] = 1.2  # a wall point at -90 deg (right)
    msg = scan_msg(0.0, math.radians(1.0), ranges)
    out = ScanAdapter(LAYOUT).convert(msg)
    i_pole = int(np.argmin(np.abs(LAYOUT.angles - math.radians(37))))
    i_wall = int(np.argmin(np.abs(LAYOUT.angles + math.radians(90))))
    assert out[i_pole] == pytest.approx(0.5)
    assert out[i_wall] == pytest.approx(1.2)
    others = np.delete(out, [i_pole, i_wall])
    assert (others == 2.0).all()  # inf -> range_max 3.5 -> the network's 2 m
    # the same lidar turning clockwise (negative increment) gives the same scan
    cw = scan_msg(0.0, -math.radians(1.0), np.roll(ranges[::-1], 1))
    np.testing.assert_array_equal(ScanAdapter(LAYOUT).convert(cw), out)
    # mounted backwards: its 37 deg is the robot's -143 deg (outside the network's 270 deg)
    # and its -90 deg the robot's +90 deg
    back = ScanAdapter(LAYOUT, yaw_offset=math.pi).convert(msg)
    i_left = int(np.argmin(np.abs(LAYOUT.angles - math.radians(90))))
    assert back[i_left] == pytest.approx(1.2)
    assert back.min() == pytest.approx(1.2) and (np.delete(back, i_left) == 2.0).all()


def test_inf_nan_and_out_of_range_rules() -> None:
    n = 271
    inc = math.radians(1.0)
    ranges = np.full(n, 1.5)
    ranges[10] = -np.inf  # too close -> range_min of the scan (0.12)
    ranges[100:104] = np.nan  # no measurement: neighbours decide
    ranges[200] = 0.0  # a driver's "no measurement" below range_min
    ranges[250] = 9.0  # above range_max -> range_max
    msg = scan_msg(-math.radians(135), inc, ranges)
    out = ScanAdapter(LAYOUT).convert(msg)
    ang = LAYOUT.angles
    near = lambda deg: int(np.argmin(np.abs(ang - math.radians(deg))))  # noqa: E731
    assert out[near(10 - 135)] == pytest.approx(0.12)
    assert out[near(101.5 - 135)] == pytest.approx(1.5)  # NaN left out of the pooling
    assert out[near(200 - 135)] == pytest.approx(1.5)
    assert out[near(250 - 135)] == pytest.approx(1.5)  # 9 -> 3.5 m, but 1.5 m beside it
    # a whole sector of NaN takes the smaller neighbour
    ranges = np.full(n, 1.8)
    ranges[:135] = 0.9
    ranges[120:150] = np.nan
    out = ScanAdapter(LAYOUT).convert(scan_msg(-math.radians(135), inc, ranges))
    assert out[near(135 - 135)] == pytest.approx(0.9)
    assert np.isfinite(out).all()


def test_refused_scans() -> None:
    adapter = ScanAdapter(LAYOUT, field="/scan")
    narrow = scan_msg(-math.radians(120), math.radians(1.0), np.ones(241))
    with pytest.raises(DaacInputError, match=r"/scan.angle_min/angle_max: .*-120.0 .. 120.0 deg"):
        adapter.convert(narrow)
    mostly_nan = np.full(271, np.nan)
    mostly_nan[:100] = 1.0
    with pytest.raises(DaacInputError, match="no valid reading"):
        adapter.convert(scan_msg(-math.radians(135), math.radians(1.0), mostly_nan))
    bad_len = scan_msg(-math.radians(135), math.radians(1.0), np.ones(271))
    bad_len.angle_max = math.radians(180)
    with pytest.raises(DaacInputError, match="angle_max"):
        adapter.convert(bad_len)
    bad_inc = scan_msg(-math.radians(135), 0.0, np.ones(271))
    with pytest.raises(DaacInputError, match="increment"):
        adapter.convert(bad_inc)
    below_zero = scan_msg(-math.radians(135), math.radians(1.0), np.ones(271), rmin=-0.5)
    with pytest.raises(DaacInputError, match=r"/scan.range_max: range_min -0.5.*0 <= range_min"):
        adapter.convert(below_zero)  # before, a -0.3 m reading passed as valid
    at_zero = scan_msg(-math.radians(135), math.radians(1.0), np.ones(271), rmin=0.0)
    assert (adapter.convert(at_zero) == 1.0).all()  # range_min 0 is a valid limit


def test_geometry() -> None:
    assert yaw_from_quaternion(0, 0, math.sin(0.6), math.cos(0.6)) == pytest.approx(1.2)
    assert yaw_from_quaternion(0, 0, 1, 0) == pytest.approx(math.pi)
    d, phi = goal_polar(1.0, 1.0, math.pi / 2, 0.0, 1.0)  # goal to the robot's left
    assert d == pytest.approx(1.0) and phi == pytest.approx(math.pi / 2)


def _feed(bridge: NavBridge, robot: SimRobot, now: float) -> None:
    bridge.on_scan(SimpleNamespace(**robot.scan()), now)
    bridge.on_odom(*robot.pose, now)


def test_watchdog_and_goals(nav: Navigator) -> None:
    robot = SimRobot("open-corner")
    bridge = NavBridge(nav)
    assert bridge.decide(0.0).reason == "waiting for scan"
    _feed(bridge, robot, 0.0)
    assert bridge.decide(0.1).reason == "no goal"
    bridge.add_goal(*robot.goals[0])
    cmd = bridge.decide(0.2)
    assert cmd.reason == "drive" and not cmd.is_stop and cmd.lam is not None
    bridge.on_odom(*robot.pose, 1.0)  # odometry goes on, the scan stops at t = 0
    stale = bridge.decide(0.0 + bridge.scan_timeout + 0.01)
    assert stale.is_stop and stale.reason == "stale scan"
    _feed(bridge, robot, 2.0)
    assert bridge.stale(2.0 + bridge.odom_timeout + 0.01) == "stale scan"
    # a refused scan keeps the previous one and counts
    with pytest.raises(DaacInputError):
        bridge.on_scan(SimpleNamespace(**{**robot.scan(), "ranges": [math.nan] * 108}), 2.1)
    assert bridge.refused_scans == 1 and bridge.scan_time == 2.0
    # reaching: a pose on the goal stops and reports
    bridge.on_odom(*robot.goals[0], 0.0, 2.1)
    done = bridge.decide(2.1)
    assert done.is_stop and done.reason == "goal reached"
    assert done.events[0]["goal"] == list(robot.goals[0]) and done.events[0]["remaining"] == 0
    assert bridge.decide(2.2).reason == "no goal"


def test_goal_messages_are_queued_in_the_pose_frame_and_refused_in_another(nav: Navigator) -> None:
    """The one goal handler both ROS nodes call (its frame rule, log line and status)."""
    bridge = NavBridge(nav)
    ok = bridge.on_goal(1.0, 2.0, "/odom", "odom")  # a ROS 1 leading slash is the same frame
    assert not ok.refused and ok.log == "daac: goal (1.00, 2.00) queued, 1 pending"
    assert ok.event == {"event": "goal queued", "goal": [1.0, 2.0], "pending": 1}
    assert bridge.on_goal(3.0, 4.0, "", "odom").event["pending"] == 2  # no frame: the pose's
    # no odometry yet, so no pose frame: a goal naming a frame is held (it might be
    # followed in another frame) and judged once odometry comes; an empty frame_id then
    # is taken as any
    early = bridge.on_goal(5.0, 6.0, "map", "")
    assert not early.refused and "held until the first odometry" in early.log
    assert early.event == {"event": "goal held", "frame": "map", "reason": "no odometry yet"}
    assert list(bridge.goals) == [(1.0, 2.0), (3.0, 4.0)]  # held, not queued
    assert bridge.release_held("") == [] and bridge.held  # still no odometry: kept
    bridge.on_odom(0.0, 0.0, 0.0, 0.0)
    (late,) = bridge.release_held("")  # odometry without a frame_id
    assert late.event == {"event": "goal queued", "goal": [5.0, 6.0], "pending": 3}
    assert not bridge.held and bridge.release_held("") == []
    bad = bridge.on_goal(7.0, 8.0, "map", "odom")
    assert bad.refused and "frame 'map', the robot's pose in 'odom'" in bad.log
    assert bad.event == {"event": "goal refused", "frame": "map", "expected": "odom"}
    assert list(bridge.goals) == [(1.0, 2.0), (3.0, 4.0), (5.0, 6.0)]  # the refused one is not
    one = NavBridge(nav, queue_goals=False)  # like move_base: a new goal replaces the pending
    one.on_goal(1.0, 2.0, "odom", "odom")
    assert one.on_goal(3.0, 4.0, "odom", "odom").event["pending"] == 1
    assert list(one.goals) == [(3.0, 4.0)]


def drive(
    nav: Navigator, scenario: str, seed: int, steps: int, **bridge_args: Any
) -> tuple[SimRobot, NavBridge, list[Any]]:
    """The bridge (``NavBridge(nav, **bridge_args)``) drives the simulated robot through
    every goal, one decision per dt; the commands it sent."""
    robot = SimRobot(scenario, seed=seed)
    bridge = NavBridge(nav, **bridge_args)
    for g in robot.goals:
        bridge.add_goal(*g)
    t, commands = 0.0, []
    for _ in range(steps):
        _feed(bridge, robot, t)
        cmd = bridge.decide(t)
        commands.append(cmd)
        if (cmd.reason == "goal reached" and not bridge.goals) or robot.collided:
            break
        robot.step(cmd.v, cmd.w, nav.dt)
        t += nav.dt
    return robot, bridge, commands


@pytest.mark.parametrize("scenario", ["open-corner", "three-goals"])
def test_bridge_drives_the_simulator_to_every_goal(nav: Navigator, scenario: str) -> None:
    robot, bridge, _ = drive(nav, scenario, seed=0, steps=1200)
    assert not robot.collided
    assert bridge.reached == len(robot.goals), (robot.pose, bridge.goals)
    x, y, _ = robot.pose
    assert math.dist((x, y), robot.goals[-1]) <= bridge.c_reach


def test_sim_robot_integrates_commands() -> None:
    robot = SimRobot("open-corner", noise_std=0.0)
    x0, y0, yaw0 = robot.pose
    robot.step(0.2, 0.0, 1.0)
    x1, y1, yaw1 = robot.pose
    assert math.dist((x0, y0), (x1, y1)) == pytest.approx(0.2)
    assert yaw1 == pytest.approx(yaw0)
    robot.step(0.0, 0.5, 1.0)
    assert robot.pose[2] == pytest.approx(yaw0 + 0.5)


def _wall_ahead(dist: float, layout: LidarLayout) -> np.ndarray:
    """Ranges on ``layout`` of an infinite wall ``dist`` metres ahead, across the heading."""
    c = np.cos(layout.angles)
    r = np.where(c > 1e-6, dist / np.maximum(c, 1e-6), np.inf)
    return np.minimum(r, layout.range_max).astype(np.float32)


def test_shield_filter_overrides_a_drive_into_a_wall_and_nothing_else(nav: Navigator) -> None:
    from daac.ros.shielded import navigator_shield, shield_filter
    from daac.runtime.navigator import Decision
    from daac.safety import Shield
    from daac.sim.config import LidarConfig, RobotConfig

    filt = shield_filter(nav)
    k = nav.num_actions
    q = np.zeros((1, k))
    q[0, 0] = 1.0  # the navigator wants straight ahead at full speed (a1)
    d = Decision(np.array([0]), np.zeros(1), np.zeros(1), q, q, q)
    open_scan = np.full(nav.lidar.beams, nav.lidar.range_max, dtype=np.float32)
    assert filt(open_scan, d) == 0  # nothing in sight: the navigator's action runs
    wall = _wall_ahead(0.3, nav.lidar)
    chosen = filt(wall, d)
    assert chosen != 0
    # the same decision as a shield built by hand for the paper's robot and this lidar
    lay = nav.lidar
    ref = Shield(RobotConfig(), LidarConfig(range_max=lay.range_max, noise_std=0.0))
    assert chosen == int(ref.decide(wall[None], d.action, d.q).action[0])
    assert navigator_shield(nav).robot == RobotConfig()


def test_bridge_with_the_shield_drives_open_corner(nav: Navigator) -> None:
    from daac.ros.shielded import shield_filter

    robot, bridge, _ = drive(nav, "open-corner", 0, 1200, shield=shield_filter(nav))
    assert not robot.collided
    assert bridge.reached == len(robot.goals)


def test_bridge_with_recovery_actions_turns_in_place_and_drives_open_corner(
    nav: Navigator,
) -> None:
    """``shield_actions: spin-stop``: the bridge sends the shield's own in-place turn where
    nothing else is safe, holds its direction, forgets it when it stops; and drives
    open-corner to its goal without a collision."""
    from daac.errors import DaacInputError
    from daac.ros.shielded import bridge_shield

    with pytest.raises(DaacInputError, match="shield_actions"):
        bridge_shield(nav, False, "spin-stop")
    assert bridge_shield(nav, False) is None
    robot, bridge, _ = drive(
        nav, "open-corner", 0, 1200, shield=bridge_shield(nav, True, "spin-stop")
    )
    assert not robot.collided and bridge.reached == len(robot.goals)

    bridge = NavBridge(nav, shield=bridge_shield(nav, True, "spin-stop"))
    lay = nav.lidar
    wall = scan_msg(lay.angle_min, lay.angle_increment, _wall_ahead(0.2, lay), rmax=lay.range_max)
    bridge.add_goal(3.0, 0.0)  # straight ahead, behind a wall 2.3 cm from the disc
    turns = []
    for k in range(3):
        bridge.on_scan(wall, 0.2 * k)
        bridge.on_odom(0.0, 0.0, 0.0, 0.2 * k)
        cmd = bridge.decide(0.2 * k)
        assert cmd.reason == "drive" and cmd.shielded and cmd.action in (6, 7)
        assert cmd.v == 0.0 and abs(cmd.w) == pytest.approx(0.6)  # the shield's (v, w)
        turns.append(cmd.w)
    assert len(set(turns)) == 1  # the held direction
    held = bridge.shield._rec.held  # type: ignore[union-attr]
    assert held.shape == (1,) and held[0] != 0.0
    assert bridge.decide(10.0).reason == "stale scan"  # the bridge stops the robot...
    assert bridge.shield._rec.held.shape == (0,)  # type: ignore[union-attr]  # ...and it forgets


def test_held_messages_are_judged_in_order_against_the_odometry_frame(nav: Navigator) -> None:
    """What came before the first odometry is judged by the frame rule once the pose's
    frame is known: the right frame queued, another refused, a path followed; at most
    HELD_MAX are kept."""
    from daac.bridge.core import HELD_MAX

    bridge = NavBridge(nav)
    bridge.on_goal(1.0, 0.0, "odom", "")
    bridge.on_goal(2.0, 0.0, "map", "")
    assert not bridge.goals and len(bridge.held) == 2
    bridge.on_odom(0.0, 0.0, 0.0, 0.0)
    ok, bad = bridge.release_held("odom")
    assert ok.event["event"] == "goal queued" and list(bridge.goals) == [(1.0, 0.0)]
    assert bad.refused and bad.event == {
        "event": "goal refused",
        "frame": "map",
        "expected": "odom",
    }
    many = NavBridge(nav)
    for k in range(HELD_MAX + 3):
        many.on_goal(float(k), 0.0, "odom", "")
    assert [m[1][0] for m in many.held] == [float(k) for k in range(3, HELD_MAX + 3)]
    path = NavBridge(nav)
    assert path.on_path([(0.0, 0.0), (1.0, 0.0)], "odom", "").event["event"] == "path held"
    path.on_odom(0.0, 0.0, 0.0, 0.0)
    (followed,) = path.release_held("odom")
    assert followed.event["event"] == "path accepted" and path.path is not None
