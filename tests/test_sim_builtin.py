"""Built-in scenarios: every name loads; generated ones draw valid, paper-shaped episodes."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import shapely

from _maps import write_map
from _shapes import shapely_shape as shape
from daac.errors import DaacInputError
from daac.sim.builtin import load_scenario, scenario_names
from daac.sim.occupancy import OccupancyGrid
from daac.sim.scenario import Episode, Scenario
from daac.sim.world import Circle, Obstacle, World

NAMES = (
    "goal-training",
    "avoid-training",
    "cluttered",
    "turtlebot3-world",
    "bookstore",
    "open-corner",
    "three-goals",
    "turtlebot3-tour",
)
GENERATED = ("goal-training", "avoid-training", "cluttered", "turtlebot3-world", "bookstore")


def blocks(o: Obstacle, line: shapely.LineString) -> bool:
    """Does the obstacle cut the straight line? (a disc: centre within r of the line)."""
    if isinstance(o, Circle):
        return shapely.distance(line, shape(o)) < o.radius
    return shape(o).intersects(line)


def draw(scenario: Scenario, n: int, seed: int = 0) -> list[Episode]:
    rng = np.random.default_rng(seed)
    return [scenario.episode(i, rng) for i in range(n)]


def assert_valid(scenario: Scenario, ep: Episode) -> None:
    """The start disc is clear of every obstacle and no goal lies inside one."""
    start = np.array([ep.start[:2]])
    assert ep.world.clearance(start)[0] > scenario.robot.radius
    assert -math.pi <= ep.start[2] <= math.pi
    if ep.goals:
        assert not ep.world.inside_obstacle(np.array(ep.goals)).any()


@pytest.mark.parametrize("name", NAMES)
def test_every_builtin_name_loads_with_a_valid_first_episode(name: str) -> None:
    assert name in scenario_names()
    sc = load_scenario(name)
    assert sc.name == name
    ep = sc.episode(0, np.random.default_rng(0))
    assert_valid(sc, ep)
    assert len(ep.goals) <= max(sc.max_goals, 0)


@pytest.mark.parametrize("name", GENERATED)
def test_generated_scenarios_draw_valid_episodes(name: str) -> None:
    sc = load_scenario(name)
    for ep in draw(sc, 12 if name == "cluttered" else 40, seed=1):
        assert_valid(sc, ep)


@pytest.mark.parametrize("name", GENERATED)
def test_batched_resets_draw_valid_episodes(name: str) -> None:
    """``reset_slots`` (the path the envs take) places every robot clear of obstacles."""
    sc = load_scenario(name)
    n = 6 if name == "cluttered" else 64
    sim = sc.make_sim(n)
    idx = np.arange(n)
    goals, ngoals = sc.reset_slots(sim, idx, np.random.default_rng(2))
    sim.observe(idx, np.random.default_rng(3))
    assert (sim.clearance > 0.0).all()
    assert not sim.collided.any()
    for i in idx:
        g = goals[i, : ngoals[i]]
        assert not sim.world(int(i)).inside_obstacle(g).any() if len(g) else True


def test_goal_training_goals_fill_the_10m_square() -> None:
    sc = load_scenario("goal-training")
    eps = draw(sc, 300)
    goals = np.array([ep.goals[0] for ep in eps])
    assert all(ep.start == (0.0, 0.0, 0.0) and len(ep.goals) == 1 for ep in eps)
    assert (np.abs(goals) <= 5.0).all()
    assert (np.hypot(*goals.T) >= sc.min_distance).all()  # type: ignore[attr-defined]
    assert (goals.max(axis=0) > 4.0).all() and (goals.min(axis=0) < -4.0).all()
    assert not sc.episode(0, np.random.default_rng(0)).world.obstacles


def test_goal_training_side_is_an_option() -> None:
    sc = load_scenario("goal-training", side=2.0)
    goals = np.array([ep.goals[0] for ep in draw(sc, 100)])
    assert (np.abs(goals) <= 1.0).all()
    with pytest.raises(DaacInputError):
        load_scenario("goal-training", sidee=2.0)


def test_avoid_training_rooms_are_7m_redrawn_each_episode_robot_at_origin() -> None:
    sc = load_scenario("avoid-training")
    eps = draw(sc, 20)
    for ep in eps:
        x0, y0, x1, y1 = ep.world.extent()
        assert (x1 - x0, y1 - y0) == pytest.approx((7.0, 7.0), abs=0.01)
        assert ep.start[:2] == (0.0, 0.0)
        assert ep.goals == ()
        assert len(ep.world.circles) > 0 and len(ep.world.segments) > 4  # walls + boxes
    layouts = {ep.world.segments.tobytes() + ep.world.circles.tobytes() for ep in eps}
    assert len(layouts) == len(eps)
    assert len({ep.start[2] for ep in eps}) == len(eps)  # random headings


def test_three_goals_each_behind_an_obstacle() -> None:
    sc = load_scenario("three-goals")
    (ep,) = [sc.episode(i, np.random.default_rng(0)) for i in range(sc.num_episodes or 0)]
    assert len(ep.goals) == 3
    assert math.dist(ep.goals[0], ep.goals[1]) == pytest.approx(4.5, abs=0.25)
    legs = zip([ep.start[:2], *ep.goals[:-1]], ep.goals, strict=True)
    for k, (a, b) in enumerate(legs):
        line = shapely.LineString([a, b])
        assert any(blocks(o, line) for o in ep.world.obstacles), f"leg {k} is open"


def test_open_corner_goal_is_behind_the_walls() -> None:
    sc = load_scenario("open-corner")
    ep = sc.episode(0, np.random.default_rng(0))
    line = shapely.LineString([ep.start[:2], ep.goals[0]])
    assert any(blocks(o, line) for o in ep.world.obstacles)


def test_turtlebot3_tour_uses_the_map() -> None:
    sc = load_scenario("turtlebot3-tour")
    ep = sc.episode(0, np.random.default_rng(0))
    assert ep.world.grid is not None and sc.grid is ep.world.grid
    assert len(ep.goals) == 4
    assert_valid(sc, ep)


def test_cluttered_is_deterministic_for_a_seed() -> None:
    sc = load_scenario("cluttered")
    a, b = draw(sc, 3, seed=9), draw(sc, 3, seed=9)
    for ea, eb in zip(a, b, strict=True):
        assert ea.world == eb.world and ea.start == eb.start and ea.goals == eb.goals
    c = draw(sc, 3, seed=10)
    assert [e.world for e in c] != [e.world for e in a]


def free_space(world: World, radius: float) -> shapely.Geometry:
    """Where the robot centre may be: the room shrunk and the obstacles grown by ``radius``.

    Discs are grown as 256-gons (within 8e-5 r of the true disc, far below the
    free-space margins of a reachable goal)."""
    grown = [
        shapely.Point(o.center).buffer(o.radius + radius, quad_segs=64)
        if isinstance(o, Circle)
        else shape(o).buffer(radius, quad_segs=64)
        for o in world.obstacles
    ]
    assert world.bounds is not None
    return shapely.box(*world.bounds).buffer(-radius).difference(shapely.union_all(grown))


@pytest.mark.parametrize("seed", range(6))
def test_cluttered_goal_is_reachable_by_the_robot_disc(seed: int) -> None:
    sc = load_scenario("cluttered")
    (ep,) = draw(sc, 1, seed=seed)
    free = free_space(ep.world, sc.config.robot_radius)  # type: ignore[attr-defined]
    start, goal = shapely.Point(ep.start[:2]), shapely.Point(ep.goals[0])
    region = [p for p in shapely.get_parts(free) if p.covers(start)]
    assert len(region) == 1 and region[0].covers(goal)
    assert start.distance(goal) >= sc.config.min_goal_distance  # type: ignore[attr-defined]


def grid_regions(grid: OccupancyGrid, pts: np.ndarray) -> np.ndarray:
    """The 4-connected region of free cells each point (M, 2) lies in (BFS on cell indices)."""
    h, w = grid.shape
    label = np.full((h, w), -1)
    for start in zip(*np.nonzero(~grid.occupied), strict=True):
        if label[start] >= 0:
            continue
        label[start] = start[0] * w + start[1]
        q = deque([start])
        while q:
            i, j = q.popleft()
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if 0 <= a < h and 0 <= b < w and not grid.occupied[a, b] and label[a, b] < 0:
                    label[a, b] = label[start]
                    q.append((a, b))
    x0, y0, yaw = grid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = pts[:, 0] - x0, pts[:, 1] - y0
    j = np.floor((c * dx + s * dy) / grid.resolution).astype(int)
    i = np.floor((-s * dx + c * dy) / grid.resolution).astype(int)
    return label[i, j]


@pytest.mark.parametrize("name", ["turtlebot3-world", "bookstore"])
def test_map_pairs_are_clear_apart_and_connected(name: str) -> None:
    sc = load_scenario(name)
    eps = draw(sc, 100)
    starts = np.array([ep.start[:2] for ep in eps])
    goals = np.array([ep.goals[0] for ep in eps])
    world = eps[0].world
    need = sc.robot.radius + sc.clearance  # type: ignore[attr-defined]
    assert (world.clearance(starts) > need).all() and (world.clearance(goals) > need).all()
    assert (np.hypot(*(starts - goals).T) >= sc.min_distance).all()  # type: ignore[attr-defined]
    assert sc.grid is not None
    np.testing.assert_array_equal(grid_regions(sc.grid, starts), grid_regions(sc.grid, goals))


def test_bookstore_is_the_shipped_bookstore_map() -> None:
    sc = load_scenario("bookstore")
    assert sc.grid is not None and sc.grid.source is not None
    assert Path(sc.grid.source).parent.name == "bookstore"
    assert sc.grid.shape == (384, 384) and sc.grid.resolution == pytest.approx(0.05)
    assert sc.grid.origin == (-10.0, -10.0, 0.0)
    assert sc.min_distance == 3.0  # type: ignore[attr-defined]
    assert (Path(sc.grid.source).parent / "ATTRIBUTION.md").is_file()
    # the episodes span the store, not one aisle
    starts = np.array([ep.start[:2] for ep in draw(sc, 50)])
    assert np.ptp(starts[:, 0]) > 8 and np.ptp(starts[:, 1]) > 8


@pytest.mark.parametrize("origin", [[-1.0, -1.0, 0.0], [0.3, -0.7, 0.0], [0.5, 0.2, 0.8]])
def test_map_pairs_never_join_separate_rooms(tmp_path: Path, origin: list[float]) -> None:
    """Two rooms with no door between them: a start in one never gets a goal in the other."""
    rows = ["#" * 41] + ["#" + "." * 19 + "#" + "." * 19 + "#"] * 15 + ["#" * 41]
    path = write_map(tmp_path, rows, 0.1, origin)
    sc = load_scenario("turtlebot3-world", map_path=str(path), min_distance=0.5)
    assert sc.grid is not None
    eps = draw(sc, 200)
    starts = np.array([ep.start[:2] for ep in eps])
    goals = np.array([ep.goals[0] for ep in eps])
    regions = grid_regions(sc.grid, starts)
    assert len(set(regions.tolist())) == 2  # both rooms are used
    np.testing.assert_array_equal(regions, grid_regions(sc.grid, goals))


def test_unknown_name_suggests_the_nearest() -> None:
    with pytest.raises(DaacInputError, match="did you mean 'three-goals'"):
        load_scenario("three-goal")
    with pytest.raises(DaacInputError, match="unknown scenario"):
        load_scenario("no-such-scenario-at-all")
