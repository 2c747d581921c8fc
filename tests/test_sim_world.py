"""World geometry against shapely: inside_obstacle, clearance, and the robot collision test."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from _shapes import shapely_shape
from daac.sim import kernels as K
from daac.sim.batch import BatchSim
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.occupancy import OccupancyGrid
from daac.sim.procedural import ClutteredConfig, cluttered_episode
from daac.sim.world import Box, Circle, Polygon, Wall, World

TOL = 1e-9  # metres

# ----------------------------------------------------------------------------- shapely mirror


class Reference:
    """Exact inside/clearance of a world: shapely for shapes, bounds and cells; discs
    analytically (a disc's distance is |p - c| - r exactly, no polygon needed)."""

    def __init__(self, world: World) -> None:
        shapes = [shapely_shape(o) for o in world.obstacles if not isinstance(o, Circle)]
        if world.grid is not None:
            shapes += list(grid_squares(world.grid))
        self.solid = shapely.union_all(shapes) if shapes else None
        self.discs = np.array(
            [(*o.center, o.radius) for o in world.obstacles if isinstance(o, Circle)]
        ).reshape(-1, 3)
        self.room = shapely.box(*world.bounds) if world.bounds is not None else None

    def inside(self, pts: np.ndarray) -> np.ndarray:
        p = shapely.points(pts)
        out = np.zeros(len(pts), dtype=bool)
        if self.solid is not None:
            out |= shapely.covers(self.solid, p)
        for cx, cy, r in self.discs:
            out |= np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) <= r
        if self.room is not None:
            out |= ~shapely.contains_properly(self.room, p)
        return out

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Distance to the nearest obstacle surface from points outside every obstacle."""
        p = shapely.points(pts)
        d = np.full(len(pts), np.inf)
        if self.solid is not None:
            d = np.minimum(d, shapely.distance(self.solid, p))
        for cx, cy, r in self.discs:
            d = np.minimum(d, np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - r)
        if self.room is not None:
            d = np.minimum(d, shapely.distance(self.room.exterior, p))
        return d

    def near_surface(self, pts: np.ndarray, eps: float = 1e-7) -> np.ndarray:
        """Points so close to a surface that inside/outside is a matter of rounding."""
        p = shapely.points(pts)
        out = np.zeros(len(pts), dtype=bool)
        if self.solid is not None:
            out |= shapely.distance(self.solid.boundary, p) < eps
        for cx, cy, r in self.discs:
            out |= np.abs(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - r) < eps
        if self.room is not None:
            out |= shapely.distance(self.room.exterior, p) < eps
        return out


def grid_squares(grid: OccupancyGrid) -> np.ndarray:
    """Occupied cells as shapely squares in the world (origin pose applied by hand)."""
    r = grid.resolution
    x0, y0, yaw = grid.origin
    i, j = np.nonzero(grid.occupied)
    c, s = math.cos(yaw), math.sin(yaw)
    gx = np.stack([j, j + 1, j + 1, j], -1) * r
    gy = np.stack([i, i, i + 1, i + 1], -1) * r
    return shapely.polygons(np.stack([x0 + c * gx - s * gy, y0 + s * gx + c * gy], -1))


# ----------------------------------------------------------------------------- worlds

HAND_MADE = World(
    obstacles=(
        Circle((1.5, 1.0), 0.4),
        Box((-1.5, 1.5), (1.2, 0.4), 0.6),
        Box((2.5, -1.5), (0.3, 1.5), -2.2),
        Polygon(((0.0, -3.0), (1.0, -3.2), (0.6, -2.0), (0.3, -2.6))),
        Polygon(((-3.5, 0.0), (-2.5, 0.5), (-3.0, 1.5))[::-1]),  # clockwise
        Wall((-1.0, -1.0), (0.5, -0.2), thickness=0.3),
    ),
    bounds=(-4.0, -3.5, 4.0, 3.5),
)


def rotated_grid(seed: int) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    occ = rng.random((9, 13)) < 0.3
    return OccupancyGrid(occ, 0.3, (-1.0, 0.5, rng.uniform(-math.pi, math.pi)))


WORLDS = {
    "hand-made": lambda: HAND_MADE,
    "cluttered": lambda: cluttered_episode(ClutteredConfig(), np.random.default_rng(5))[0],
    "grid": lambda: World(grid=rotated_grid(1)),
    "grid+shapes": lambda: World(
        obstacles=(Circle((0.0, 0.0), 0.5), Box((1.0, 1.0), (0.4, 0.2), 1.0)),
        grid=rotated_grid(2),
        bounds=(-5.0, -5.0, 5.0, 5.0),
    ),
}


def sample(world: World, n: int, seed: int) -> np.ndarray:
    x0, y0, x1, y1 = world.extent()
    return np.random.default_rng(seed).uniform([x0 - 1, y0 - 1], [x1 + 1, y1 + 1], size=(n, 2))


def checked_points(name: str, seed: int) -> tuple[World, Reference, np.ndarray]:
    """A named world, its shapely reference and 4000 points not too close to a surface."""
    world = WORLDS[name]()
    ref = Reference(world)
    pts = sample(world, 4000, seed)
    return world, ref, pts[~ref.near_surface(pts)]


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_inside_obstacle_matches_shapely(name: str) -> None:
    world, ref, pts = checked_points(name, 1)
    inside = world.inside_obstacle(pts)
    np.testing.assert_array_equal(inside, ref.inside(pts))
    assert 0.05 < inside.mean() < 0.95


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_clearance_matches_shapely(name: str) -> None:
    world, ref, pts = checked_points(name, 2)
    inside = ref.inside(pts)
    d = world.clearance(pts)
    assert (d[inside] == 0.0).all()
    np.testing.assert_allclose(d[~inside], ref.distance(pts[~inside]), rtol=0, atol=TOL)


@settings(max_examples=100, deadline=None)
@given(
    x=st.floats(-6.0, 6.0),
    y=st.floats(-6.0, 6.0),
    reach=st.floats(0.01, 3.0),
)
def test_clearance_batch_is_exact_up_to_reach(x: float, y: float, reach: float) -> None:
    world = WORLDS["grid+shapes"]()
    pt = np.array([[x, y]])
    full = K.clearance_batch(pt, world)[0]
    capped = K.clearance_batch(pt, world, reach)[0]
    assert capped == pytest.approx(min(full, reach), abs=TOL)


def test_inside_obstacle_bounds_edges_count_as_outside() -> None:
    world = World(bounds=(-1.0, -2.0, 1.0, 2.0))
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -2.0], [1.5, 0.0], [0.999, 1.999]])
    assert world.inside_obstacle(pts).tolist() == [False, True, True, True, False]


# ----------------------------------------------------------------------------- collision


def sensed(world: World, xy: tuple[float, float], radius: float) -> tuple[float, bool]:
    """(clearance, collided) of a robot of ``radius`` standing at ``xy``."""
    sim = BatchSim(1, RobotConfig(radius=radius), LidarConfig(noise_std=0.0), grid=world.grid)
    sim.set_world(0, world)
    sim.pose[0] = (*xy, 0.3)
    sim.observe(np.zeros(1, dtype=np.int64), None)
    return float(sim.clearance[0]), bool(sim.collided[0])


@pytest.mark.parametrize(
    ("world", "touch"),
    [
        (World(obstacles=(Circle((1.0, 0.0), 0.5),)), (0.25, 0.0)),  # |p - c| - r = 0.25
        (World(obstacles=(Box((1.5, 0.0), (1.0, 1.0)),)), (0.75, 0.0)),  # face at x = 1
        (World(bounds=(-1.0, -1.0, 1.0, 1.0)), (0.75, 0.5)),
        (World(grid=OccupancyGrid(np.ones((1, 1), bool), 0.5, (1.0, -0.25, 0.0))), (0.75, 0.0)),
    ],
    ids=["circle", "box", "bounds", "grid"],
)
def test_robot_disc_touching_an_obstacle_is_a_collision(
    world: World, touch: tuple[float, float]
) -> None:
    radius = 0.25
    c, hit = sensed(world, touch, radius)  # the disc's edge exactly on the surface
    assert hit and c <= 0.0
    c, hit = sensed(world, (touch[0] + 0.01, touch[1]), radius)  # overlapping
    assert hit and c == pytest.approx(-0.01, abs=TOL)
    c, hit = sensed(world, (touch[0] - 1e-6, touch[1]), radius)  # a hair away
    assert not hit and c == pytest.approx(1e-6, abs=TOL)


@pytest.mark.parametrize("seed", range(3))
def test_robot_clearance_is_shapely_distance_minus_radius(seed: int) -> None:
    world, _, _ = cluttered_episode(ClutteredConfig(), np.random.default_rng(seed))
    ref = Reference(world)
    pts = sample(world, 400, 10 + seed)
    pts = pts[~ref.inside(pts)]
    radius = 0.177
    sim = BatchSim(len(pts), RobotConfig(radius=radius), LidarConfig(noise_std=0.0))
    for i in range(len(pts)):
        sim.set_world(i, world)
    sim.pose[:, :2] = pts
    sim.observe(np.arange(len(pts)), None)
    expected = np.minimum(ref.distance(pts) - radius, K.CLEARANCE_CAP)
    np.testing.assert_allclose(sim.clearance, expected, rtol=0, atol=TOL)
    np.testing.assert_array_equal(sim.collided, expected <= 0.0)
    assert sim.collided.any() and not sim.collided.all()


# ----------------------------------------------------------------------------- bare edges


def test_worlds_of_bare_edges_compare_by_their_edges() -> None:
    walled = World(obstacles=(Box((1.0, 0.0), (0.4, 0.6)),), bounds=(-2.0, -2.0, 2.0, 2.0))
    bare = World.from_arrays(walled.segments, walled.circles)
    np.testing.assert_array_equal(bare.segments, walled.segments)
    assert bare != World()  # the walls are part of the world, not a cache beside it
    assert bare == World.from_arrays(walled.segments.copy(), walled.circles)
    assert hash(bare) == hash(World.from_arrays(walled.segments.copy(), walled.circles))
    moved = walled.segments.copy()
    moved[0, 0] += 0.5
    assert bare != World.from_arrays(moved, walled.circles)
    assert World.from_arrays(moved, walled.circles).segments[0, 0] == moved[0, 0]
    # a bare edge sees and stops the robot like the wall it came from; it has no inside
    assert bare.clearance(np.array([[0.0, 0.0]]))[0] == pytest.approx(0.8)
    assert not bare.inside_obstacle(np.array([[1.0, 0.0], [3.0, 0.0]])).any()


def test_a_room_drawn_in_the_kernel_comes_back_with_its_shapes() -> None:
    from daac.sim.builtin import AvoidTraining
    from daac.sim.procedural import room_from_slot

    sc = AvoidTraining()
    sim = sc.make_sim(2)
    sc.reset_slots(sim, np.arange(2), np.random.default_rng(0))
    half = sc.room.half_size
    for i in range(2):
        world = sim.world(i)
        segs, circs = sim.segs[i, : sim.nseg[i]], sim.circs[i, : sim.ncirc[i]]
        assert world == room_from_slot(segs, circs, half)
        assert sorted(map(tuple, world.segments)) == sorted(map(tuple, segs))  # same edges
        boxes = [o for o in world.obstacles if isinstance(o, Polygon)]
        assert boxes
        inside = [b.vertices().mean(axis=0) for b in boxes] + [[half + 0.5, 0.0]]
        assert world.inside_obstacle(np.array(inside)).all()  # boxes are solid, outside is wall
