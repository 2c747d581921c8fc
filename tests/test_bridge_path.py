"""daac.bridge: following a global planner's path (NavBridge.on_path), the export's planner
c_T, and the simulated robot driven along an L-shaped path round a block (no ROS)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from daac.bridge import NavBridge, layout_scan
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.setups import DEFAULT_SETUP, setup_named
from daac.planning import PlannerConfig
from daac.planning.follow import PathFollower as PlanningFollower
from daac.ros.sim_robot import SimRobot
from daac.runtime import Navigator
from daac.runtime.path import PathFollower, densify

L_PATH = [(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)]  # 6 m: east 3 m, then north 3 m


@pytest.fixture(scope="module")
def exports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The shipped default setup's export, and seek's with a planner c_T of 2."""
    base = tmp_path_factory.mktemp("nav")
    seek2 = dataclasses.replace(setup_named("seek"), planner_c_t=2.0)
    return {
        "default": export_navigator(
            base / "default", setup_named(DEFAULT_SETUP), setup_name=DEFAULT_SETUP
        ),
        "seek2": export_navigator(base / "seek2", seek2, onnx=False),
    }


@pytest.fixture(scope="module")
def nav(exports: dict[str, Path]) -> Navigator:
    return Navigator.load(exports["default"])


def _at(
    bridge: NavBridge, x: float, y: float, yaw: float, now: float, ranges: float | None = None
) -> None:
    """A scan (open, nothing in sight, or every beam at ``ranges`` m) and the pose (x, y,
    yaw) at time ``now``."""
    lay = bridge.nav.lidar
    scan = layout_scan(lay, np.full(lay.beams, lay.range_max if ranges is None else ranges))
    bridge.on_scan(SimpleNamespace(**scan), now)
    bridge.on_odom(x, y, yaw, now)


def test_the_bridge_and_the_planner_share_one_follower_and_lookahead(nav: Navigator) -> None:
    assert PlanningFollower is PathFollower
    assert NavBridge(nav).lookahead == PlannerConfig().lookahead == 2.0
    # the ROS nodes hand the raw parameter over: a bool or a string is one clear error
    for bad in (0.0, -1.0, math.inf, math.nan, True, "2", None):
        with pytest.raises(DaacInputError, match="lookahead"):
            NavBridge(nav, lookahead=bad)  # type: ignore[arg-type]
    assert NavBridge(nav, lookahead=3).lookahead == 3.0  # an int, as rosparam may give


def test_following_a_path_on_the_robot_needs_no_numba_torch_or_shapely(
    exports: dict[str, Path],
) -> None:
    """A fresh interpreter: the bridge follows a path with the navigator on numpy alone."""
    code = (
        "import sys, numpy as np\n"
        "from types import SimpleNamespace\n"
        "from daac.bridge import NavBridge, layout_scan\n"
        "from daac.runtime import Navigator\n"
        f"b = NavBridge(Navigator.load({str(exports['seek2'])!r}))\n"
        "b.on_path([(0, 0), (3, 0), (3, 3)], 'odom', 'odom')\n"
        "lay = b.nav.lidar\n"
        "b.on_scan(SimpleNamespace(**layout_scan(lay, np.full(lay.beams, 2.0))), 0.0)\n"
        "b.on_odom(2.0, 0.0, 0.0, 0.0)\n"
        "c = b.decide(0.0)\n"
        "bad = [m for m in ('torch', 'numba', 'gymnasium', 'shapely', 'daac.planning')"
        " if m in sys.modules]\n"
        "print(c.reason, c.carrot, bad)\n"
        "sys.exit(1 if bad or np.hypot(c.carrot[0] - 3, c.carrot[1] - 1) > 1e-9 else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_densify_keeps_corners_and_drops_repeats() -> None:
    d = densify(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.12]]), step=0.05)
    assert d[0].tolist() == [0.0, 0.0] and d[-1].tolist() == [1.0, 0.12]
    assert [1.0, 0.0] in d.tolist()  # the corner is a vertex
    seg = np.hypot(*np.diff(d, axis=0).T)
    assert seg.max() <= 0.05 + 1e-12 and seg.min() > 0.0
    assert len(d) == 1 + 20 + 3


def test_carrot_on_a_straight_path(nav: Navigator) -> None:
    bridge = NavBridge(nav)
    assert bridge.on_path([(0.0, 0.0), (10.0, 0.0)], "odom", "odom").event["points"] == 2
    _at(bridge, 1.0, 0.1, 0.0, 0.0)
    cmd = bridge.decide(0.0)
    assert cmd.reason == "drive" and cmd.carrot == pytest.approx((3.0, 0.0))
    assert cmd.d_g == pytest.approx(2.0)  # min(lookahead, 9 m left)
    assert cmd.phi_g == pytest.approx(math.atan2(-0.1, 2.0))
    # facing north, the carrot is to the robot's right
    _at(bridge, 1.5, 0.0, math.pi / 2, 0.2)
    cmd = bridge.decide(0.2)
    assert cmd.carrot == pytest.approx((3.5, 0.0)) and cmd.phi_g == pytest.approx(-math.pi / 2)


def test_carrot_round_an_l_shaped_path_and_the_distance_told_near_its_end(
    nav: Navigator,
) -> None:
    bridge = NavBridge(nav)
    reply = bridge.on_path(L_PATH, "/odom", "odom")  # a leading slash is the same frame
    assert not reply.refused
    assert reply.event == {"event": "path accepted", "goal": [3.0, 3.0], "length": 6.0, "points": 3}
    # 2 m ahead of (2, 0): 1 m to the corner, then 1 m up the second leg
    _at(bridge, 2.0, 0.0, 0.0, 0.0)
    cmd = bridge.decide(0.0)
    assert cmd.carrot == pytest.approx((3.0, 1.0)) and cmd.d_g == pytest.approx(2.0)
    assert cmd.phi_g == pytest.approx(math.pi / 4)
    assert cmd.lam is not None and cmd.lam > 0.0  # 4 m of path left: eq. (15) leaves lambda
    # 1.5 m of path left: the carrot is the end, told at 1.5 m (the path left, not 2 m;
    # 5 cm off the path, the straight distance to the end is a hair longer)
    _at(bridge, 3.05, 1.5, math.pi / 2, 0.2)
    cmd = bridge.decide(0.2)
    assert cmd.carrot == pytest.approx((3.0, 3.0)) and cmd.d_g == pytest.approx(
        math.hypot(0.05, 1.5)
    )
    # 0.6 m of path left: outside D_g (0.5 m, the default `partner-crops`'s), lambda stays
    _at(bridge, 3.0, 2.4, math.pi / 2, 0.4)
    cmd = bridge.decide(0.4)
    assert cmd.d_g == pytest.approx(0.6) and cmd.lam is not None and cmd.lam > 0.0
    # within D_g of the end along the path: eq. (15) sets lambda to 0
    _at(bridge, 3.0, 2.6, math.pi / 2, 0.5)
    cmd = bridge.decide(0.5)
    assert cmd.d_g == pytest.approx(0.4) and cmd.lam == 0.0
    # the projection never runs backwards along the path
    _at(bridge, 0.5, 0.0, 0.0, 0.6)
    assert bridge.decide(0.6).carrot == pytest.approx((3.0, 3.0))


def test_projection_past_the_end_and_arrival(nav: Navigator) -> None:
    bridge = NavBridge(nav)
    bridge.on_path(L_PATH, "odom", "odom")
    # beyond the end, 0.6 m from it (more than c_reach): steer back to the end, told its
    # real distance, 0.6 m, though no path is left (the simulator would replan here)
    _at(bridge, 3.0, 3.6, 0.0, 0.0)
    cmd = bridge.decide(0.0)
    assert cmd.reason == "drive" and cmd.carrot == pytest.approx((3.0, 3.0))
    assert cmd.d_g == pytest.approx(0.6) and cmd.phi_g == pytest.approx(-math.pi / 2)
    # within c_reach of the last point: goal reached, stopped, the path cleared
    _at(bridge, 3.1, 2.85, 0.0, 0.2)
    done = bridge.decide(0.2)
    assert done.is_stop and done.reason == "goal reached" and bridge.path is None
    event = done.events[0]
    assert event["goal"] == [3.0, 3.0] and event["path"] is True and event["remaining"] == 0
    assert bridge.reached == 1
    assert bridge.decide(0.3).reason == "no goal"


def test_beside_the_end_of_a_path_avoidance_stays_on(nav: Navigator) -> None:
    """Projected onto the path's end (no path left) from 1.2 m beside it, with obstacles
    close all round: told the end's real distance, as a goal there would be, so eq. (15)
    keeps lambda > 0 (told 0 m, it would set lambda to 0 and drive at the end blind).
    0.4 m past the end, inside D_g (0.5 m, the default `partner-crops`'s), lambda is 0 as it is
    for a goal there."""
    bridge = NavBridge(nav)
    bridge.on_path([(0.0, 0.0), (3.0, 0.0)], "odom", "odom")
    _at(bridge, 0.0, 0.0, 0.0, 0.0)
    bridge.decide(0.0)
    for now, (x, y, avoiding) in enumerate([(3.0, 1.2, True), (3.4, 0.0, False)], start=1):
        _at(bridge, x, y, -math.pi / 2, float(now), ranges=0.4)
        on_path = bridge.decide(float(now))
        assert on_path.carrot == pytest.approx((3.0, 0.0))
        assert on_path.d_g == pytest.approx(math.hypot(3.0 - x, y))
        assert on_path.lam is not None and (on_path.lam > 0.0) is avoiding
        as_goal = NavBridge(nav.behind_planner())  # the rule a path runs (its planner c_T)
        as_goal.add_goal(3.0, 0.0)
        _at(as_goal, x, y, -math.pi / 2, 0.0, ranges=0.4)
        goal = as_goal.decide(0.0)
        assert (on_path.d_g, on_path.phi_g) == pytest.approx((goal.d_g, goal.phi_g))
        assert on_path.lam == pytest.approx(goal.lam)


def test_a_path_sent_again_is_picked_up_where_the_robot_is(nav: Navigator) -> None:
    """A planner republishes its path; the robot has moved on along it meanwhile."""
    bridge = NavBridge(nav)
    _at(bridge, 3.0, 1.5, math.pi / 2, 0.0)
    bridge.on_path(L_PATH, "odom", "odom")
    assert bridge.decide(0.0).carrot == pytest.approx((3.0, 3.0))  # not (2, 0) behind it
    # a one-point path is the path from the robot to that point
    bridge.on_path([(3.0, 4.5)], "odom", "odom")
    cmd = bridge.decide(0.0)
    assert cmd.carrot == pytest.approx((3.0, 3.5)) and cmd.d_g == pytest.approx(2.0)


def test_a_new_path_is_picked_up_on_its_nearby_leg_not_a_later_one(nav: Navigator) -> None:
    """A hairpin: 3 m east, 0.6 m north, 3 m back west. A robot near the first leg's start,
    a little nearer the last leg, picks the path up on the first leg (not 6 m on, at
    the end, across whatever parts the legs)."""
    bridge = NavBridge(nav)
    _at(bridge, 0.5, 0.32, 0.0, 0.0)
    bridge.on_path([(0.0, 0.0), (3.0, 0.0), (3.0, 0.6), (0.0, 0.6)], "odom", "odom")
    cmd = bridge.decide(0.0)
    assert cmd.carrot == pytest.approx((2.5, 0.0))  # 2 m on from (0.5, 0)
    assert cmd.d_g == pytest.approx(2.0)
    # far from every vertex (more than replan_distance): the nearest one still
    _at(bridge, 1.0, 3.0, 0.0, 0.1)
    bridge.on_path([(0.0, 0.0), (3.0, 0.0), (3.0, 0.6), (0.0, 0.6)], "odom", "odom")
    assert bridge.decide(0.1).carrot == pytest.approx((0.0, 0.6))  # from (1, 0.6), 1 m left


def test_a_path_republished_after_arrival_is_not_reached_again(nav: Navigator) -> None:
    bridge = NavBridge(nav)
    _at(bridge, 3.0, 2.9, math.pi / 2, 0.0)
    bridge.on_path(L_PATH, "odom", "odom")
    assert bridge.decide(0.0).events[0]["reached"] == 1
    again = bridge.on_path(L_PATH, "odom", "odom")  # a planner's last publication, late
    assert not again.refused and bridge.path is None
    assert again.event == {"event": "path ignored", "goal": [3.0, 3.0], "reason": "reached already"}
    assert not again.quiet  # said once; a planner republishing each cycle is not repeated
    assert bridge.on_path(L_PATH, "odom", "odom").quiet
    _at(bridge, 3.05, 2.95, math.pi / 2, 0.2)  # still there
    assert bridge.set_path(L_PATH) is None and bridge.path is None
    still = bridge.decide(0.2)
    assert still.reason == "no goal" and not still.events and bridge.reached == 1
    # once the robot has left, the same path is a new one, and its end is reached anew
    _at(bridge, 3.0, 2.0, math.pi / 2, 0.4)
    assert bridge.on_path(L_PATH, "odom", "odom").event["event"] == "path accepted"
    _at(bridge, 3.0, 2.9, math.pi / 2, 0.6)
    assert bridge.decide(0.6).events[0]["reached"] == 2
    assert not bridge.on_path(L_PATH, "odom", "odom").quiet  # a new arrival: said again
    # another path's end is not "reached already"
    assert bridge.on_path([(3.0, 2.9), (5.0, 2.9)], "odom", "odom").event["event"] == (
        "path accepted"
    )


def test_paths_in_a_frame_before_any_odometry_are_held(nav: Navigator) -> None:
    """Goals' rule: before the first odometry the pose's frame is not known (unless
    goal_frame gives it), so a path naming a frame is held, not followed in odom, and
    judged against the odometry's frame once it comes."""
    bridge = NavBridge(nav)
    early = bridge.on_path(L_PATH, "map", "")
    assert not early.refused and bridge.path is None
    assert early.event == {"event": "path held", "frame": "map", "reason": "no odometry yet"}
    assert "held until the first odometry" in early.log
    assert not bridge.on_path(L_PATH, "", "").refused  # no frame: the pose's, whatever it is
    assert not bridge.on_path(L_PATH, "map", "map").refused  # goal_frame set
    bridge.on_odom(0.0, 0.0, 0.0, 0.0)
    (late,) = bridge.release_held("odom")  # the held map path meets an odom pose: refused
    assert late.refused and late.event == {
        "event": "path refused",
        "frame": "map",
        "expected": "odom",
    }
    assert not bridge.on_path(L_PATH, "map", "").refused  # odometry without a frame_id


def test_frames_and_goals_and_paths_exclude_each_other(nav: Navigator) -> None:
    bridge = NavBridge(nav)
    bad = bridge.on_path(L_PATH, "map", "odom")
    assert bad.refused and "path refused: it is in frame 'map', the robot's pose in 'odom'" in (
        bad.log
    )
    assert bad.event == {"event": "path refused", "frame": "map", "expected": "odom"}
    assert bridge.path is None
    nan = bridge.on_path([(0.0, 0.0), (math.nan, 1.0)], "odom", "odom")
    assert nan.refused and nan.event["event"] == "path refused" and bridge.path is None
    odd = bridge.on_path([0.0, 1.0, 2.0], "odom", "odom")
    assert odd.refused and "(x, y) points" in odd.event["error"]
    # poses with z are refused, not reshaped into other points (6 of them, ending at 0, 0)
    for bad_shape in ([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)], [0.0, 1.0], [[[0, 0]]]):
        xyz = bridge.on_path(bad_shape, "odom", "odom")
        assert xyz.refused and xyz.event["event"] == "path refused" and bridge.path is None
        assert "(x, y) points" in xyz.event["error"]
        with pytest.raises(DaacInputError, match=r"\(M, 2\)"):
            bridge.set_path(bad_shape)
    # a path drops the pending goals...
    bridge.on_goal(1.0, 1.0, "odom", "odom")
    assert bridge.on_path(L_PATH, "", "odom").event["event"] == "path accepted"
    assert not bridge.goals and bridge.path is not None
    # ...a goal drops the path (and says so)...
    g = bridge.on_goal(5.0, 5.0, "odom", "odom")
    assert g.event == {
        "event": "goal queued",
        "goal": [5.0, 5.0],
        "pending": 1,
        "path cleared": True,
    }
    assert bridge.path is None and list(bridge.goals) == [(5.0, 5.0)]
    _at(bridge, 0.0, 0.0, 0.0, 0.0)
    assert bridge.decide(0.0).carrot is None  # driving to the goal, not a carrot
    # ...and an empty path clears a path: the robot stops
    bridge.on_path(L_PATH, "odom", "odom")
    empty = bridge.on_path([], "odom", "odom")
    assert not empty.refused and empty.event == {"event": "path cleared"}
    assert bridge.path is None and bridge.decide(0.1).reason == "no goal"


def test_export_records_planner_c_t_and_the_path_decides_with_it(
    exports: dict[str, Path], nav: Navigator
) -> None:
    meta = json.loads((exports["seek2"] / "navigator.json").read_text())
    assert meta["rule"]["planner_c_t"] == 2.0 and meta["rule"]["c_t"] == 5.0
    assert meta["format_version"] == 1  # a key with a default: no new version
    default = json.loads((exports["default"] / "navigator.json").read_text())
    assert "planner_c_t" in default["rule"]
    assert default["rule"]["planner_c_t"] == setup_named(DEFAULT_SETUP).planner_c_t
    seek2 = Navigator.load(exports["seek2"])
    assert seek2.rule.planner_c_t == 2.0 and seek2.rule.c_t == 5.0
    on_path = seek2.behind_planner()
    assert on_path.rule.c_t == 2.0 and on_path.goal_net is seek2.goal_net
    assert seek2.summary() == "daac, numpy, c_T 5 (2 on a path)"
    # the bridge: c_T 2 on a path, 5 to a goal, with the same scan and (d_g, phi_g)
    bridge = NavBridge(seek2)
    bridge.on_path([(0.0, 0.0), (10.0, 0.0)], "odom", "odom")
    _at(bridge, 1.0, 0.0, 0.0, 0.0)
    on = bridge.decide(0.0)
    scan = bridge.scan
    assert scan is not None
    v_o = float(seek2.decide(scan, np.array([2.0, 0.0])).v_o[0])
    k_d = seek2.rule.k_d
    assert on.lam == pytest.approx(math.exp(-k_d * (v_o - 2.0)), rel=1e-6)
    bridge.on_goal(3.0, 0.0, "odom", "odom")
    off = bridge.decide(0.0)
    assert off.d_g == pytest.approx(2.0) and off.phi_g == pytest.approx(0.0)
    assert off.lam == pytest.approx(math.exp(-k_d * (v_o - 5.0)), rel=1e-6)


def test_an_older_export_without_planner_c_t_loads_as_null(
    exports: dict[str, Path], tmp_path: Path
) -> None:
    import shutil

    old = shutil.copytree(exports["seek2"], tmp_path / "old")
    meta = json.loads((old / "navigator.json").read_text())
    del meta["rule"]["planner_c_t"]  # as written before session 10
    (old / "navigator.json").write_text(json.dumps(meta))
    nav = Navigator.load(old)
    assert nav.rule.planner_c_t is None and nav.behind_planner() is nav
    assert nav.summary() == "daac, numpy"
    meta["rule"]["planner_c_t"] = "2"
    (old / "navigator.json").write_text(json.dumps(meta))
    with pytest.raises(DaacInputError, match=r"rule\.planner_c_t"):
        Navigator.load(old)


# A 4 x 4 m room with a 1.2 m block between the start (0.5, 0.5) and the end of the path
# (3.5, 3.5): the straight line crosses the block; the L-shaped path runs round it by the
# south-east corner, 0.9 m off the block.
BLOCK_WORLD = """\
name: l-path
world:
  obstacles:
    - box: {center: [2.0, 2.0], size: [1.2, 1.2], yaw: 0.0}
    - wall: {from: [-0.5, -0.5], to: [4.5, -0.5], thickness: 0.1}
    - wall: {from: [4.5, -0.5], to: [4.5, 4.5], thickness: 0.1}
    - wall: {from: [4.5, 4.5], to: [-0.5, 4.5], thickness: 0.1}
    - wall: {from: [-0.5, 4.5], to: [-0.5, -0.5], thickness: 0.1}
episodes:
  - start: [0.5, 0.5, 0.0]
    goals: [[3.5, 3.5]]
"""
BLOCK_PATH = [(0.5, 0.5), (3.5, 0.5), (3.5, 3.5)]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = float(np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * (b - a)))))


def test_the_simulated_robot_follows_an_l_shaped_path_round_a_block(
    nav: Navigator, tmp_path: Path
) -> None:
    """The shipped default export, behind the bridge, drives the simulator along the path
    to its end: no collision, never far from the path, past its corner."""
    world = tmp_path / "l-path.yaml"
    world.write_text(BLOCK_WORLD)
    robot = SimRobot(str(world), seed=0)
    bridge = NavBridge(nav)
    assert not bridge.on_path(BLOCK_PATH, "odom", "odom").refused
    t, poses, commands = 0.0, [], []
    for _ in range(400):
        bridge.on_scan(SimpleNamespace(**robot.scan()), t)
        bridge.on_odom(*robot.pose, t)
        cmd = bridge.decide(t)
        commands.append(cmd)
        poses.append(robot.pose[:2])
        if cmd.reason == "goal reached" or robot.collided:
            break
        robot.step(cmd.v, cmd.w, nav.dt)
        t += nav.dt
    assert not robot.collided
    assert commands[-1].reason == "goal reached" and commands[-1].events[0]["path"] is True
    assert math.dist(robot.pose[:2], BLOCK_PATH[-1]) <= bridge.c_reach
    assert all(c.carrot is not None for c in commands[:-1])  # the carrot led all the way
    pts = np.asarray(BLOCK_PATH)
    off = [
        min(_segment_distance(np.asarray(p), pts[i], pts[i + 1]) for i in range(2)) for p in poses
    ]
    # driven to the end as a goal instead (add_goal), the same robot grazes the block (0.00 m
    # clearance), strays 0.76 m from the path and passes 1.09 m from its corner; on the path:
    # 0.36 m, 0.50 m and 0.72 m (seeds 0-4 alike)
    assert max(off) < 0.6, max(off)
    assert min(math.dist(p, BLOCK_PATH[1]) for p in poses) < 0.8  # round the south-east corner
    assert robot.min_clearance > 0.2, robot.min_clearance
