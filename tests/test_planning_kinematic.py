"""The kinematic planner (hybrid A* over the robot's actions) and the carrot's turn limit."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from daac.planning import Costmap, PathFollower, PlannerConfig
from daac.planning.follow import poses_to_path
from daac.planning.lattice import HEADING_BINS, primitives
from daac.sim import constants as C
from daac.sim.action_sets import action_table
from daac.sim.builtin import load_scenario
from daac.sim.occupancy import OccupancyGrid
from daac.sim.world import World

TABLE1 = np.asarray(C.ACTIONS, dtype=np.float64)


def corridor_world() -> World:
    """A 0.8 m corridor (narrower than Table 1's 1.02 m turning sweep) from x = 0.4 to
    3.4 m, opening at its east end into a 2 m room where a Table 1 robot can turn."""
    occ = np.ones((60, 120), dtype=bool)  # 3 m x 6 m, 5 cm cells
    occ[26:42, 1:68] = False  # the corridor: y 1.3-2.1 m
    occ[8:52, 68:110] = False  # the room: x 3.4-5.5, y 0.4-2.6 m
    return World(grid=OccupancyGrid(occ, 0.05, (0.0, 0.0, 0.0)))


def drivable(poses: np.ndarray, actions: np.ndarray) -> bool:
    """Each pose follows the one before by one primitive of ``actions`` (the last is the goal)."""
    prims = primitives(actions)
    for a, b in itertools.pairwise(poses[:-1]):
        ok = False
        for v, w, dur in prims:
            t = a[2] + w * dur
            if abs(w) > 1e-9:
                x = a[0] + v / w * (math.sin(t) - math.sin(a[2]))
                y = a[1] - v / w * (math.cos(t) - math.cos(a[2]))
            else:
                x, y = a[0] + v * dur * math.cos(a[2]), a[1] + v * dur * math.sin(a[2])
            dt = math.atan2(math.sin(t - b[2]), math.cos(t - b[2]))
            ok |= math.hypot(x - b[0], y - b[1]) < 1e-6 and abs(dt) < 1e-6
        if not ok:
            return False
    return True


def test_primitives_are_the_actions_driven_a_step_or_turned_a_bin() -> None:
    p = primitives(np.asarray(action_table("spin-stop")))
    assert len(p) == 7  # stop dropped
    drive, spin = p[p[:, 0] != 0], p[p[:, 0] == 0]
    np.testing.assert_allclose(np.abs(drive[:, 0]) * drive[:, 2], 0.1)
    np.testing.assert_allclose(np.abs(spin[:, 1]) * spin[:, 2], 2 * math.pi / HEADING_BINS)
    with pytest.raises(ValueError, match="no motion"):
        primitives(np.zeros((1, 2)))


def test_a_table1_robot_facing_away_is_planned_forward_and_round_in_the_room() -> None:
    world = corridor_world()
    cm = Costmap(world, PlannerConfig(kinematic=True))
    start, goal = np.array([2.4, 1.7, 0.0]), np.array([0.8, 1.7])  # the goal behind it
    grid = cm.plan(start[:2], goal)
    assert grid is not None and grid[1, 0] < start[0]  # the grid path starts backwards
    poses = cm.plan_poses(start, goal, TABLE1)
    assert poses is not None
    np.testing.assert_allclose(poses[-1, :2], goal)
    assert np.hypot(*(poses[-2, :2] - goal)) <= C.C_REACH
    assert drivable(poses, TABLE1)
    assert poses[:, 0].max() > 3.4  # it turns round in the room, the only place it can
    assert world.clearance(poses[:-1, :2]).min() > C.ROBOT_RADIUS
    # with turns in place it turns on the spot instead
    spin = np.asarray(action_table("spin-stop"))
    turned = cm.plan_poses(start, goal, spin)
    assert turned is not None and drivable(turned, spin) and turned[:, 0].max() < 2.6


def test_kinematic_paths_on_the_maps_keep_the_disc_off_the_walls() -> None:
    for name in ("turtlebot3-world", "bookstore"):
        sc = load_scenario(name)
        cm = Costmap(sc.world, PlannerConfig(kinematic=True))
        found = 0
        for k in range(6):
            ep = sc.episode(k, np.random.default_rng([11, k]))
            poses = cm.plan_poses(np.asarray(ep.start), np.asarray(ep.goals[0]), TABLE1)
            if poses is None:
                continue  # a start no sequence of actions leaves (the grid path is used)
            found += 1
            assert drivable(poses, TABLE1)
            assert sc.world.clearance(poses[:-1, :2]).min() > C.ROBOT_RADIUS
        assert found >= 4, name


def test_the_carrot_stays_within_a_quarter_turn_of_driven_path() -> None:
    # a U-turn of radius 0.4 m then back: 3 m ahead lies on the way back, behind the robot
    a = np.linspace(-math.pi / 2, math.pi / 2, 40)
    arc = np.column_stack([2.0 + 0.4 * np.cos(a), 0.4 + 0.4 * np.sin(a), a + math.pi / 2])
    out = np.column_stack([np.linspace(0, 1.95, 40), np.zeros(40), np.zeros(40)])
    back = np.column_stack([np.linspace(1.95, 0, 40), np.full(40, 0.8), np.full(40, math.pi)])
    pts, turning = poses_to_path(np.vstack([out, arc, back]))
    assert turning[-1] == pytest.approx(math.pi, abs=0.05)
    free = PathFollower(pts, lookahead=3.0, replan_distance=0.5)
    capped = PathFollower(pts, 3.0, 0.5, turning, turn_limit=math.pi / 2)
    robot = np.array([1.6, 0.0])
    c_free, _, _ = free.update(robot)
    c_cap, _, _ = capped.update(robot)
    assert c_free[0] < robot[0]  # behind the robot
    assert c_cap[0] > robot[0] and c_cap[1] <= 0.4 + 1e-6  # ahead, before the turn's apex
    with pytest.raises(ValueError, match="one value per path point"):
        PathFollower(pts, 2.0, 0.5, turning[:-1])


def test_poses_to_path_merges_turns_in_place() -> None:
    poses = np.array([[0, 0, 0], [0, 0, 0.5], [0, 0, 1.0], [0.1, 0.0, 1.0], [0.2, 0.0, 1.2]])
    pts, turning = poses_to_path(poses)
    assert len(pts) == 3
    np.testing.assert_allclose(turning, [0.0, 0.0, 0.2])
