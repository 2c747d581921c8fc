"""The lidar against exact references, and its invariants (hypothesis).

References: shapely intersects a LineString ray of length range_max with each
polygon / segment / cell square; discs use the analytic ray-circle formula.
Only poses in free space are compared: from inside an obstacle the kernel
reports 0, which the references do not model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from _shapes import shapely_shape
from daac.errors import DaacInputError
from daac.sim.batch import BatchSim
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import scan_world
from daac.sim.occupancy import OccupancyGrid, builtin_map_path, load_ros_map
from daac.sim.procedural import ClutteredConfig, RoomConfig, cluttered_episode, room_world
from daac.sim.world import Box, Circle, Polygon, Wall, World

TOL = 1e-6  # metres
LIDAR = LidarConfig()
FULL_CIRCLE = LidarConfig(beams=181, fov=2 * math.pi)  # beams behind the robot too
ONE_BEAM = LidarConfig(beams=1)

# ----------------------------------------------------------------------------- references


def rays(poses: np.ndarray, angles: np.ndarray, length: float) -> tuple[np.ndarray, ...]:
    """Origins (R, 2), unit directions (R, 2) and LineStrings (R,) of every beam, row-major."""
    a = poses[:, 2:3] + angles[None, :]
    dirs = np.stack([np.cos(a), np.sin(a)], axis=-1).reshape(-1, 2)
    origins = np.repeat(poses[:, :2], len(angles), axis=0)
    lines = shapely.linestrings(np.stack([origins, origins + length * dirs], axis=1))
    return origins, dirs, lines


def polygon_hits(origins: np.ndarray, lines: np.ndarray, geoms: np.ndarray) -> np.ndarray:
    """Distance from each ray origin to the first point of ``geoms`` on its ray, else inf.

    The intersection of a ray with a shape lies on the ray, so its distance from
    the origin is the distance of the first point the ray meets.
    """
    out = np.full(len(lines), np.inf)
    if len(geoms) == 0:
        return out
    li, gi = shapely.STRtree(geoms).query(lines, predicate="intersects")
    d = shapely.distance(shapely.points(origins[li]), shapely.intersection(lines[li], geoms[gi]))
    np.minimum.at(out, li, d)
    return out


def circle_hits(origins: np.ndarray, dirs: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """First hit of each ray (origin outside every disc) on discs (C, 3), analytically.

    Along the ray, the foot of the perpendicular from the centre is at ``proj``;
    the ray enters the disc half a chord, sqrt(r^2 - perp^2), before it.
    """
    out = np.full(len(origins), np.inf)
    for cx, cy, r in circles:
        rel = np.array([cx, cy]) - origins
        proj = np.einsum("ij,ij->i", rel, dirs)
        perp2 = np.einsum("ij,ij->i", rel, rel) - proj**2
        half2 = r * r - perp2
        hit = (half2 >= 0.0) & (proj > 0.0)
        t = np.where(hit, proj - np.sqrt(np.maximum(half2, 0.0)), np.inf)
        out = np.minimum(out, t)
    return out


def reference_scan(
    geoms: np.ndarray, circles: np.ndarray, poses: np.ndarray, lidar: LidarConfig
) -> np.ndarray:
    """Exact ranges (M, beams) to shapely geometries and analytic discs, capped at range_max."""
    origins, dirs, lines = rays(poses, lidar.angles, lidar.range_max)
    d = np.minimum(polygon_hits(origins, lines, geoms), circle_hits(origins, dirs, circles))
    return np.minimum(d, lidar.range_max).reshape(len(poses), lidar.beams)


def shapes_of(world: World) -> tuple[np.ndarray, np.ndarray]:
    """(shapely geometries, discs (C, 3)) of a world built from obstacle objects and bounds."""
    geoms = [shapely_shape(o) for o in world.obstacles if not isinstance(o, Circle)]
    if world.bounds is not None:
        geoms.append(shapely.box(*world.bounds).exterior)  # a wall of zero thickness
    circles = [(*o.center, o.radius) for o in world.obstacles if isinstance(o, Circle)]
    return np.array(geoms, dtype=object), np.array(circles, dtype=float).reshape(-1, 3)


def outside(poses: np.ndarray, solids: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """The poses more than 1e-6 m from every solid (or segment) and disc."""
    keep = np.ones(len(poses), dtype=bool)
    if len(solids):
        keep &= ~shapely.dwithin(shapely.union_all(solids), shapely.points(poses[:, :2]), 1e-6)
    for cx, cy, r in circles:
        keep &= np.hypot(poses[:, 0] - cx, poses[:, 1] - cy) > r + 1e-6
    return poses[keep]


def free_poses(
    region: tuple[float, float, float, float],
    solids: np.ndarray,
    circles: np.ndarray,
    n: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """``n`` poses uniform in ``region``, more than 1e-6 m from every solid and disc."""
    x0, y0, x1, y1 = region
    out = np.zeros((0, 3))
    while len(out) < n:
        p = rng.uniform([x0, y0, -math.pi], [x1, y1, math.pi], size=(4 * n, 3))
        out = np.vstack([out, outside(p, solids, circles)])
    return out[:n]


def assert_scans_match(kernel: np.ndarray, ref: np.ndarray) -> None:
    err = np.abs(kernel - ref)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= TOL, f"pose {worst[0]} beam {worst[1]}: {kernel[worst]} vs {ref[worst]}"


# ----------------------------------------------------------------------------- worlds

HAND_MADE = {
    "bounded": World(
        obstacles=(
            Circle((1.5, 1.0), 0.4),
            Circle((-2.0, -2.5), 0.15),
            Box((-1.5, 1.5), (1.2, 0.4), 0.6),
            Box((2.5, -1.5), (0.3, 1.5), -2.2),
            Polygon(((0.0, -3.0), (1.0, -3.2), (0.6, -2.0), (0.3, -2.6))),  # concave
            Polygon(((-3.5, 0.0), (-2.5, 0.5), (-3.0, 1.5))),
            Wall((-1.0, -1.0), (0.5, -0.2), thickness=0.3),
            Wall((3.0, 1.0), (3.0, 3.5), thickness=0.1),
        ),
        bounds=(-4.0, -4.0, 4.0, 4.0),
    ),
    "open": World(
        obstacles=(
            Circle((0.0, 2.0), 1.0),
            Box((2.0, 0.0), (0.5, 0.5), math.pi / 4),
            Polygon(
                tuple(
                    (math.cos(a) * r, -2 + math.sin(a) * r)
                    for a, r in zip(
                        np.linspace(0, 2 * math.pi, 10, endpoint=False), [1.0, 0.4] * 5, strict=True
                    )
                )
            ),  # a star
            Wall((-3.0, -1.0), (-2.0, 1.0), thickness=0.2),
        ),
    ),
}


@pytest.mark.parametrize("lidar", [LIDAR, FULL_CIRCLE, ONE_BEAM], ids=["270deg", "360deg", "1beam"])
@pytest.mark.parametrize("name", sorted(HAND_MADE))
def test_hand_made_worlds(name: str, lidar: LidarConfig) -> None:
    world = HAND_MADE[name]
    geoms, circles = shapes_of(world)
    solids = np.array([g for g in geoms if g.geom_type == "Polygon"], dtype=object)
    poses = free_poses((-4.0, -4.0, 4.0, 4.0), solids, circles, 400, np.random.default_rng(7))
    scan = scan_world(world, poses, lidar.angles, lidar.range_max)
    ref = reference_scan(geoms, circles, poses, lidar)
    assert_scans_match(scan, ref)
    assert (ref < lidar.range_max).mean() > 0.2  # the worlds are seen, not just empty space


@pytest.mark.parametrize("seed", range(4))
def test_avoid_training_rooms(seed: int) -> None:
    cfg = RoomConfig()
    world = room_world(cfg, np.random.default_rng(seed))
    segs = world.segments
    circles = world.circles
    geoms = shapely.linestrings(segs.reshape(-1, 2, 2))
    # the boxes (polygons) as solids; the walls are the world's bounds
    boxes = shapely.polygons([o.vertices() for o in world.obstacles if not isinstance(o, Circle)])
    assert world.bounds == (-cfg.half_size, -cfg.half_size, cfg.half_size, cfg.half_size)
    h = cfg.half_size
    poses = free_poses((-h, -h, h, h), boxes, circles, 250, np.random.default_rng(100 + seed))
    scan = scan_world(world, poses, LIDAR.angles, LIDAR.range_max)
    assert_scans_match(scan, reference_scan(geoms, circles, poses, LIDAR))


@pytest.mark.parametrize("seed", range(4))
def test_cluttered_worlds(seed: int) -> None:
    world, _, _ = cluttered_episode(ClutteredConfig(), np.random.default_rng(seed))
    geoms, circles = shapes_of(world)
    solids = geoms[:-1]  # all but the bounds ring
    poses = free_poses(world.bounds, solids, circles, 250, np.random.default_rng(200 + seed))
    scan = scan_world(world, poses, LIDAR.angles, LIDAR.range_max)
    assert_scans_match(scan, reference_scan(geoms, circles, poses, LIDAR))


# ----------------------------------------------------------------------------- occupancy grids


def cell_squares(grid: OccupancyGrid, cells: np.ndarray) -> np.ndarray:
    """Cells (K, 2) rows (i, j) as shapely squares in the world, rotated by the origin yaw."""
    r = grid.resolution
    x0, y0, yaw = grid.origin
    i, j = cells[:, 0:1], cells[:, 1:2]
    local = np.stack([np.hstack([j, j + 1, j + 1, j]), np.hstack([i, i, i + 1, i + 1])], -1) * r
    c, s = math.cos(yaw), math.sin(yaw)
    world = np.stack(
        [x0 + c * local[..., 0] - s * local[..., 1], y0 + s * local[..., 0] + c * local[..., 1]],
        axis=-1,
    )
    return shapely.polygons(world)


def edge_cells(occupied: np.ndarray) -> np.ndarray:
    """Occupied cells (i, j) with a free 4-neighbour (outside the grid counts as free).

    A ray from a free point meets its first occupied cell by crossing an edge it
    shares with a free cell (through a corner only with probability zero), so
    the first hit is always on one of these: the brute force may skip the rest.
    """
    pad = np.pad(occupied, 1, constant_values=False)
    free_nb = ~pad[:-2, 1:-1] | ~pad[2:, 1:-1] | ~pad[1:-1, :-2] | ~pad[1:-1, 2:]
    return np.argwhere(occupied & free_nb)


def slab_hits(
    origins: np.ndarray, dirs: np.ndarray, lines: np.ndarray, boxes: np.ndarray
) -> np.ndarray:
    """Entry distance of each ray into axis-aligned boxes (K, 4) xmin, ymin, xmax, ymax
    (slab test per candidate pair; shapely's tree only proposes the pairs)."""
    out = np.full(len(origins), np.inf)
    li, bi = shapely.STRtree(shapely.box(*boxes.T)).query(lines, predicate="intersects")
    o, d, b = origins[li], dirs[li], boxes[bi]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = (b[:, [0, 2]] - o[:, 0:1]) / d[:, 0:1]
        ty = (b[:, [1, 3]] - o[:, 1:2]) / d[:, 1:2]
    t_in = np.maximum(tx.min(axis=1), ty.min(axis=1))
    t_out = np.minimum(tx.max(axis=1), ty.max(axis=1))
    hit = t_out >= np.maximum(t_in, 0.0)
    np.minimum.at(out, li[hit], np.maximum(t_in[hit], 0.0))
    return out


@pytest.fixture(scope="module")
def turtlebot3() -> OccupancyGrid:
    return load_ros_map(builtin_map_path("turtlebot3_world"))


def poses_in_free_cells(grid: OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform points inside random free cells (strictly inside: never on an edge)."""
    free = np.argwhere(~grid.occupied)
    ij = free[rng.integers(len(free), size=n)] + rng.uniform(1e-6, 1 - 1e-6, size=(n, 2))
    x0, y0, yaw = grid.origin
    assert yaw == 0.0
    xy = np.column_stack([x0 + ij[:, 1] * grid.resolution, y0 + ij[:, 0] * grid.resolution])
    return np.column_stack([xy, rng.uniform(-math.pi, math.pi, n)])


@pytest.mark.parametrize("with_shapes", [False, True], ids=["map", "map+shapes"])
def test_turtlebot3_map(turtlebot3: OccupancyGrid, with_shapes: bool) -> None:
    shapes = (Circle((0.55, 0.55), 0.15), Box((-0.55, 0.0), (0.3, 0.6), 0.4)) if with_shapes else ()
    world = World(obstacles=shapes, grid=turtlebot3)
    geoms, circles = shapes_of(world)
    poses = outside(poses_in_free_cells(turtlebot3, 800, np.random.default_rng(11)), geoms, circles)
    r = turtlebot3.resolution
    x0, y0, _ = turtlebot3.origin
    i, j = edge_cells(turtlebot3.occupied).T
    boxes = np.column_stack([x0 + j * r, y0 + i * r, x0 + (j + 1) * r, y0 + (i + 1) * r])
    origins, dirs, lines = rays(poses, LIDAR.angles, LIDAR.range_max)
    ref = np.minimum(slab_hits(origins, dirs, lines, boxes), LIDAR.range_max)
    ref = np.minimum(ref.reshape(len(poses), -1), reference_scan(geoms, circles, poses, LIDAR))
    assert_scans_match(scan_world(world, poses, LIDAR.angles, LIDAR.range_max), ref)
    assert (ref < LIDAR.range_max).mean() > 0.5


@pytest.mark.parametrize("seed", range(12))
def test_small_random_grids_with_rotated_origin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = rng.integers(3, 16, size=2)
    occupied = rng.random((h, w)) < 0.25
    occupied[rng.integers(h), rng.integers(w)] = True
    origin = (*rng.uniform(-2, 2, size=2), rng.uniform(-math.pi, math.pi))
    grid = OccupancyGrid(occupied, float(rng.uniform(0.1, 0.5)), origin)
    squares = cell_squares(grid, np.argwhere(occupied))
    ex = grid.extent()
    region = (ex[0] - 1.0, ex[1] - 1.0, ex[2] + 1.0, ex[3] + 1.0)  # some poses off the grid
    poses = free_poses(region, squares, np.zeros((0, 3)), 60, rng)
    scan = scan_world(World(grid=grid), poses, LIDAR.angles, LIDAR.range_max)
    ref = reference_scan(squares, np.zeros((0, 3)), poses, LIDAR)
    assert_scans_match(scan, ref)
    assert (ref < LIDAR.range_max).any()


# ----------------------------------------------------------------------------- properties

points = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
angles = st.floats(-math.pi, math.pi)


@st.composite
def star_polygons(draw: st.DrawFn) -> Polygon:
    """A simple polygon: vertices at increasing angles around a centre."""
    cx, cy = draw(points)
    n = draw(st.integers(3, 7))
    cuts = sorted(draw(st.lists(st.floats(0.0, 2 * math.pi), min_size=n, max_size=n)))
    gaps = np.diff([*cuts, cuts[0] + 2 * math.pi])
    assume(bool((gaps > 0.1).all()))
    radii = draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n))
    return Polygon(
        tuple(
            (cx + r * math.cos(a), cy + r * math.sin(a)) for a, r in zip(cuts, radii, strict=True)
        )
    )


obstacles = st.one_of(
    st.builds(Circle, points, st.floats(0.05, 1.0)),
    st.builds(Box, points, st.tuples(st.floats(0.05, 2.0), st.floats(0.05, 2.0)), angles),
    st.builds(
        lambda p, a, length, t: Wall(
            p, (p[0] + length * math.cos(a), p[1] + length * math.sin(a)), t
        ),
        points,
        angles,
        st.floats(0.05, 3.0),
        st.floats(0.02, 0.3),
    ),
    star_polygons(),
)
worlds = st.builds(
    World,
    st.lists(obstacles, min_size=1, max_size=6).map(tuple),
    st.sampled_from([None, (-4.0, -4.0, 4.0, 4.0), (-3.5, -4.5, 5.0, 3.9)]),
)
poses = st.tuples(st.floats(-3.4, 3.4), st.floats(-3.4, 3.4), angles)


def rotated(world: World, theta: float, shift: tuple[float, float]) -> World:
    """The world's segments and discs rotated by ``theta`` about the origin, then shifted."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    segs = world.segments.reshape(-1, 2) @ rot.T + shift
    circs = world.circles.copy()
    circs[:, :2] = circs[:, :2] @ rot.T + shift
    return World.from_arrays(segs.reshape(-1, 4), circs)


def well_conditioned(world: World, pose: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Beams whose range barely moves when the beam turns by +-eps rad.

    The range is discontinuous where a ray grazes a corner or a disc; there the
    rounding of a rotation may legitimately flip hit and miss.
    """
    a = LIDAR.angles
    lo = scan_world(world, pose, a - eps, LIDAR.range_max)[0]
    hi = scan_world(world, pose, a + eps, LIDAR.range_max)[0]
    mid = scan_world(world, pose, a, LIDAR.range_max)[0]
    return (np.abs(lo - mid) < TOL / 10) & (np.abs(hi - mid) < TOL / 10)


@settings(max_examples=150, deadline=None)
@given(
    world=worlds,
    pose=poses,
    theta=angles,
    shift=st.tuples(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0)),
)
def test_scan_is_invariant_under_moving_world_and_robot_together(
    world: World, pose: tuple[float, float, float], theta: float, shift: tuple[float, float]
) -> None:
    p = np.array(pose)
    assume(not world.inside_obstacle(p[:2])[0] and world.clearance(p[:2])[0] > 1e-3)
    c, s = math.cos(theta), math.sin(theta)
    q = np.array([c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1], p[2] + theta])
    before = scan_world(world, p, LIDAR.angles, LIDAR.range_max)[0]
    after = scan_world(rotated(world, theta, shift), q, LIDAR.angles, LIDAR.range_max)[0]
    ok = well_conditioned(world, p)
    assert ok.sum() >= LIDAR.beams - 8
    np.testing.assert_allclose(after[ok], before[ok], rtol=0, atol=TOL)


@settings(max_examples=100, deadline=None)
@given(
    world=worlds,
    start=st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0), angles),
    noise_std=st.sampled_from([0.01, 0.2, 3.0]),
    lidar_range=st.sampled_from([(0.06, 4.0), (0.0, 1.0), (0.5, 10.0)]),
    seed=st.integers(0, 2**32 - 1),
)
def test_noisy_scans_are_finite_and_within_range(
    world: World,
    start: tuple[float, float, float],
    noise_std: float,
    lidar_range: tuple[float, float],
    seed: int,
) -> None:
    lidar = LidarConfig(noise_std=noise_std, range_min=lidar_range[0], range_max=lidar_range[1])
    sim = BatchSim(3, RobotConfig(), lidar)
    rng = np.random.default_rng(seed)
    sim.seed_noise(rng)
    for i in range(3):
        sim.set_world(i, world)
    sim.pose[:] = start  # anywhere: in free space, inside an obstacle or outside the bounds
    sim.observe(np.arange(3), rng)
    scans = [sim.scan.copy()]
    for _ in range(5):
        sim.step(rng.integers(5, size=3), rng)
        scans.append(sim.scan.copy())
    scan = np.array(scans)
    assert not np.isnan(scan).any()
    assert (scan >= lidar.range_min).all()
    assert (scan <= lidar.range_max).all()
    assert not np.isnan(sim.clearance).any()


@settings(max_examples=100, deadline=None)
@given(pose=poses, distance=st.floats(0.5, 3.5), right=st.booleans())
def test_beam_zero_is_rightmost_and_last_beam_leftmost(
    pose: tuple[float, float, float], distance: float, right: bool
) -> None:
    """A small disc at -135 deg (robot frame) is seen by beam 0 only; at +135 deg by the last."""
    x, y, yaw = pose
    bearing = yaw + (-1 if right else 1) * math.radians(135.0)
    r = 0.02
    disc = Circle((x + distance * math.cos(bearing), y + distance * math.sin(bearing)), r)
    scan = scan_world(World(obstacles=(disc,)), np.array(pose), LIDAR.angles, LIDAR.range_max)[0]
    seen = 0 if right else LIDAR.beams - 1
    assert scan[seen] == pytest.approx(distance - r, abs=TOL)
    others = np.delete(scan, seen)
    assert (others == LIDAR.range_max).all()
    angles_ = LIDAR.angles
    assert angles_[0] == pytest.approx(-math.radians(135.0))
    assert angles_[-1] == pytest.approx(math.radians(135.0))
    assert (np.diff(angles_) > 0).all()


# ----------------------------------------------------------------------------- beam angles


def test_scan_world_takes_beam_angles_in_any_order_and_offset() -> None:
    """The kernel needs increasing angles in [-pi, pi]; scan_world sorts, turns and says so."""
    from types import SimpleNamespace

    world = HAND_MADE["open"]
    geoms, circles = shapes_of(world)
    solids = np.array([g for g in geoms if g.geom_type == "Polygon"], dtype=object)
    poses = free_poses((-4.0, -4.0, 4.0, 4.0), solids, circles, 60, np.random.default_rng(3))
    fwd = scan_world(world, poses, LIDAR.angles, LIDAR.range_max)
    np.testing.assert_array_equal(scan_world(world, poses, LIDAR.angles[::-1], 4.0), fwd[:, ::-1])
    perm = np.random.default_rng(0).permutation(LIDAR.beams)
    np.testing.assert_array_equal(scan_world(world, poses, LIDAR.angles[perm], 4.0), fwd[:, perm])
    # a rear-facing lidar (its angles cross +-pi), written in [0, 2*pi): the old kernel call
    # lost every beam past pi; now each one matches shapely's exact ranges
    rear = np.linspace(0.6 * math.pi, 1.4 * math.pi, 73)
    ref = reference_scan(
        geoms, circles, poses, SimpleNamespace(angles=rear, range_max=4.0, beams=73)
    )
    assert (ref[:, rear > math.pi] < 4.0).mean() > 0.2  # the beams past pi do see something
    assert_scans_match(scan_world(world, poses, rear, 4.0), ref)
    assert_scans_match(scan_world(world, poses, rear - 2 * math.pi, 4.0), ref)


@pytest.mark.parametrize(
    ("angles", "problem"),
    [
        (np.array([0.4, 0.0, 0.1, 0.2]), "not evenly spaced: gap 0.2 rad after 0.2 rad"),
        (np.array([0.2, 0.2, 0.2]), "not evenly spaced"),  # one direction three times
        (np.linspace(-4.0, 4.0, 9), "span 8 rad"),  # more than one turn
        (np.zeros((2, 3)), r"got shape \(2, 3\)"),
        (np.array([0.0, np.nan]), r"got shape \(2,\)"),
    ],
)
def test_scan_world_refuses_angles_the_kernel_cannot_cast(angles: np.ndarray, problem: str) -> None:
    with pytest.raises(DaacInputError, match=rf"angles: .*{problem}.*evenly spaced"):
        scan_world(HAND_MADE["open"], np.zeros(3), angles, 4.0)
