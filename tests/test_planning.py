"""The global planner: A* against an independent Dijkstra, the inflated costmap, the follower."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.planning import Costmap, PathFollower, PlannerConfig, astar
from daac.sim.builtin import load_scenario
from daac.sim.world import Box, World

N8 = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]


def dijkstra(cost: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float:
    """Least path cost by plain Dijkstra with A*'s move rules (lethal = inf, no corner cuts)."""
    h, w = cost.shape
    best = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == g:
            return d
        if d > best[(i, j)]:
            continue
        for di, dj in N8:
            a, b = i + di, j + dj
            if not (0 <= a < h and 0 <= b < w) or not math.isfinite(cost[a, b]):
                continue
            if di and dj and not (math.isfinite(cost[i, b]) and math.isfinite(cost[a, j])):
                continue
            nd = d + math.hypot(di, dj) * cost[a, b]
            if nd < best.get((a, b), math.inf):
                best[(a, b)] = nd
                heapq.heappush(heap, (nd, (a, b)))
    return math.inf


def path_cost(cost: np.ndarray, cells: np.ndarray) -> float:
    steps = np.diff(cells, axis=0)
    pairs = zip(steps, cells[1:], strict=True)
    return float(sum(math.hypot(*st) * cost[tuple(c)] for st, c in pairs))


@pytest.mark.parametrize("seed", range(12))
def test_astar_is_optimal_and_legal_on_random_grids(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cost = 1.0 + 3.0 * rng.random((18, 22))
    cost[rng.random(cost.shape) < 0.3] = np.inf
    free = np.argwhere(np.isfinite(cost))
    s, g = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
    cells = astar(cost, s, g)
    best = dijkstra(cost, s, g)
    if not math.isfinite(best):
        assert len(cells) == 0
        return
    assert tuple(cells[0]) == s and tuple(cells[-1]) == g
    steps = np.diff(cells, axis=0)
    assert np.abs(steps).max() == 1 and (np.abs(steps).sum(axis=1) > 0).all()  # 8-connected
    assert np.isfinite(cost[cells[:, 0], cells[:, 1]]).all()  # never a lethal cell
    for (i, j), (di, dj) in zip(cells[:-1], steps, strict=True):
        if di and dj:  # no diagonal squeezes past a lethal cell
            assert np.isfinite(cost[i, j + dj]) and np.isfinite(cost[i + di, j])
    assert path_cost(cost, cells) == pytest.approx(best, rel=1e-9)


def test_astar_reports_an_unreachable_goal_and_a_lethal_goal() -> None:
    cost = np.ones((10, 10))
    cost[:, 5] = np.inf
    assert len(astar(cost, (0, 0), (9, 9))) == 0
    assert len(astar(cost, (0, 0), (3, 5))) == 0


def test_astar_climbs_out_of_the_inflation_when_it_starts_inside() -> None:
    cost = np.ones((9, 9))
    clear = np.full((9, 9), 5.0)
    cost[:3, :] = np.inf  # a lethal band, clearance growing away from row 0
    clear[:3, :] = np.arange(3)[:, None] + 0.5
    assert len(astar(cost, (0, 4), (8, 4))) == 0  # without clearance: stuck
    cells = astar(cost, (0, 4), (8, 4), clearance=clear)
    assert tuple(cells[-1]) == (8, 4)
    lethal = ~np.isfinite(cost[cells[:, 0], cells[:, 1]])
    first_free = int(np.argmin(lethal))
    assert not lethal[first_free:].any()  # once out, it stays out
    assert (np.diff(clear[cells[: first_free + 1, 0], cells[: first_free + 1, 1]]) > 0).all()


def test_astar_gets_out_of_a_lethal_gap_where_clearance_has_no_uphill() -> None:
    # a robot in the middle of a narrow gap: every neighbour has less clearance, so
    # "climb out" alone finds nothing (the bookstore's validation episode 48 lost its path)
    cost = np.ones((9, 15))
    clear = np.full((9, 15), 5.0)
    cost[:, 3:12] = np.inf  # the gap's cells are all within the inflation
    clear[:, 3:12] = np.array([0.3, 0.32, 0.34, 0.36, 0.4, 0.36, 0.34, 0.32, 0.3])[None, :]
    assert len(astar(cost, (4, 7), (4, 0), clearance=clear)) == 0  # old rule: stuck
    cells = astar(cost, (4, 7), (4, 0), clearance=clear, radius=0.2)
    assert tuple(cells[-1]) == (4, 0)
    assert (clear[cells[:, 0], cells[:, 1]] > 0.2).all()
    assert len(astar(cost, (4, 7), (4, 0), clearance=clear, radius=0.5)) == 0  # disc too big


@pytest.mark.parametrize("name", ["turtlebot3-world", "bookstore"])
def test_map_paths_avoid_inflated_cells(name: str) -> None:
    sc = load_scenario(name)
    cfg = PlannerConfig()
    cm = Costmap(sc.world, cfg)
    # every lethal cell really is within the inflated radius of an obstacle, and vice versa
    lethal = ~np.isfinite(cm.cost)
    np.testing.assert_array_equal(lethal, cm.clearance <= cfg.robot_radius + cfg.inflation)
    for k in range(8):
        ep = sc.episode(k, np.random.default_rng([7, k]))
        path = cm.plan(np.asarray(ep.start[:2]), np.asarray(ep.goals[0]))
        assert path is not None
        np.testing.assert_allclose(path[0], ep.start[:2])
        np.testing.assert_allclose(path[-1], ep.goals[0])
        assert not cm.lethal_at(path).any()
        # densely along the polyline, the robot disc keeps the inflation margin
        t = np.linspace(0, 1, 6)[:, None, None]
        dense = (path[:-1] * (1 - t) + path[1:] * t).reshape(-1, 2)
        margin = cfg.robot_radius + cfg.inflation - cm.resolution * math.sqrt(2) / 2
        assert sc.world.clearance(dense).min() > margin


def test_a_path_goes_round_a_wall_not_through_it() -> None:
    from daac.sim.occupancy import OccupancyGrid

    occ = np.zeros((80, 60), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True  # walled in (outside the grid is free)
    occ[:45, 30] = True  # a wall from the bottom, open at the top
    world = World(grid=OccupancyGrid(occ, 0.05, (0.0, 0.0, 0.0)))
    cm = Costmap(world, PlannerConfig())
    path = cm.plan(np.array([0.5, 0.5]), np.array([2.5, 0.5]))
    assert path is not None
    assert path[:, 1].max() > 45 * 0.05 + 0.177  # over the top of the wall
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert length > 2 * (45 * 0.05 - 0.5)


def test_planning_needs_a_map_and_valid_constants() -> None:
    with pytest.raises(DaacInputError, match="no map"):
        Costmap(World(obstacles=(Box((0, 0), (1, 1)),), bounds=(-3, -3, 3, 3)))
    with pytest.raises(DaacInputError, match=r"planner\.lookahead"):
        PlannerConfig(lookahead=-1.0)
    with pytest.raises(DaacInputError, match=r"planner\.inflation"):
        PlannerConfig(inflation=float("nan"))


def test_follower_hands_out_the_point_a_lookahead_ahead() -> None:
    path = np.column_stack([np.linspace(0, 5, 101), np.zeros(101)])
    f = PathFollower(path, lookahead=1.0, replan_distance=0.3)
    carrot, strayed, left = f.update(np.array([1.0, 0.1]))
    np.testing.assert_allclose(carrot, [2.0, 0.0], atol=1e-9)
    assert not strayed and left == pytest.approx(4.0)
    for x in np.arange(1.0, 4.61, 0.08):  # drive along at 0.4 m/s
        carrot, strayed, _ = f.update(np.array([x, 0.05]))
        assert not strayed
    np.testing.assert_allclose(carrot, [5.0, 0.0])  # the end of the path
    _, strayed, _ = f.update(np.array([4.6, 0.5]))
    assert strayed
    # progress never runs backwards along the path
    _, _, left = f.update(np.array([0.0, 0.0]))
    assert left <= 0.5


def test_from_inside_the_inflation_the_robot_sees_along_the_wall_not_through_it() -> None:
    from daac.sim.occupancy import OccupancyGrid

    occ = np.zeros((60, 100), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    occ[10, 10:90] = True  # a long wall at y = 0.5 m
    occ[10:50, 50] = True  # and one across, from it up to y = 2.5 m
    world = World(grid=OccupancyGrid(occ, 0.05, (0.0, 0.0, 0.0)))
    cm = Costmap(world, PlannerConfig())
    robot = np.array([1.0, 0.8])  # 0.275 m from the wall: inside the 0.327 m inflation
    assert not np.isfinite(cm.cost[cm.cell(robot)])
    along, beyond = np.array([2.0, 0.8]), np.array([3.0, 0.8])  # the second past the cross wall
    # before: every line from inside the inflation crossed lethal cells, so the carrot
    # fell back to the nearest path point, a few cm from the robot, at any bearing
    assert cm.visible(robot, np.array([along, beyond])).tolist() == [True, False]
    assert not cm.visible(robot, np.array([[1.0, 0.3]]))[0]  # through the wall itself
    free = np.array([1.0, 1.5])  # outside the inflation nothing changes
    assert cm.visible(free, np.array([[2.0, 1.5], [2.0, 0.8]])).tolist() == [True, False]
