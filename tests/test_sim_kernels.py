"""Numba kernels: diff-drive kinematics, ray primitives, clearance, noise and BatchSim stepping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from daac.sim import kernels as K
from daac.sim.batch import BatchSim
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.world import Box, Circle, World

# Sub-steps of the reference integration. The heading of a diff-drive robot is
# linear in time, so integrating the position with the heading at each
# sub-step's midpoint is the midpoint rule on v cos(yaw + w t); its error is at
# most dt * h^2 * |v| * w^2 / 24 with h = dt / N: below 1e-12 m for the ranges drawn.
FINE_STEPS = 100_000

yaws = st.floats(-math.pi, math.pi)
coords = st.floats(-50.0, 50.0)
speeds = st.floats(-1.0, 1.0)
turn_rates = st.one_of(
    st.just(0.0),
    st.floats(-3.0, 3.0),
    st.floats(1e-14, 1e-5).flatmap(lambda m: st.sampled_from([m, -m])),  # near-straight arcs
)
periods = st.floats(0.01, 1.0)


def fine_integration(
    x: float, y: float, yaw: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """The pose after holding (v, w) for dt, by FINE_STEPS small Euler steps (see above)."""
    h = dt / FINE_STEPS
    heading = yaw + w * (np.arange(FINE_STEPS) + 0.5) * h
    return (
        x + v * h * float(np.sum(np.cos(heading))),
        y + v * h * float(np.sum(np.sin(heading))),
        yaw + w * dt,
    )


def angle_diff(a: float, b: float) -> float:
    """|a - b| as angles (modulo 2 pi)."""
    return abs(math.remainder(a - b, 2 * math.pi))


@settings(max_examples=200, deadline=None)
@given(x=coords, y=coords, yaw=yaws, v=speeds, w=turn_rates, dt=periods)
@example(x=1.0, y=2.0, yaw=0.7, v=0.4, w=0.0, dt=0.2)
@example(x=1.0, y=2.0, yaw=0.7, v=0.4, w=1.1e-12, dt=0.2)
@example(x=0.0, y=0.0, yaw=-math.pi, v=0.1, w=-0.3, dt=0.2)
def test_integrate_arc_matches_fine_integration(
    x: float, y: float, yaw: float, v: float, w: float, dt: float
) -> None:
    nx, ny, nyaw = K.integrate_arc(x, y, yaw, v, w, dt)
    rx, ry, ryaw = fine_integration(x, y, yaw, v, w, dt)
    assert abs(nx - rx) <= 1e-9
    assert abs(ny - ry) <= 1e-9
    assert angle_diff(nyaw, ryaw) <= 1e-12


@pytest.mark.parametrize("w", [0.0, 0.2, -0.3])
def test_integrate_arc_straight_and_turning_steps_of_table_1(w: float) -> None:
    v, dt = 0.4, 0.2
    nx, ny, nyaw = K.integrate_arc(0.0, 0.0, 0.0, v, w, dt)
    if w == 0.0:
        assert (nx, ny, nyaw) == (v * dt, 0.0, 0.0)
    else:  # a chord of the circle of radius v / w through the origin, centre (0, v / w)
        r = v / w
        assert math.hypot(nx, ny - r) == pytest.approx(abs(r), abs=1e-12)
        assert nyaw == pytest.approx(w * dt, abs=1e-15)


@settings(max_examples=300, deadline=None)
@given(
    yaw=st.one_of(yaws, st.sampled_from([-math.pi, math.pi, 0.0])),
    v=speeds,
    w=st.one_of(st.floats(-50.0, 50.0), st.sampled_from([0.0, math.pi, -math.pi, 5 * math.pi])),
    dt=st.one_of(periods, st.just(1.0)),
)
@example(yaw=-math.pi, v=0.4, w=0.0, dt=0.2)
@example(yaw=-math.pi + 0.06, v=0.1, w=-0.3, dt=0.2)
def test_integrate_arc_wraps_yaw(yaw: float, v: float, w: float, dt: float) -> None:
    _, _, nyaw = K.integrate_arc(0.0, 0.0, yaw, v, w, dt)
    assert -math.pi < nyaw <= math.pi
    assert angle_diff(nyaw, yaw + w * dt) <= 1e-9


def test_ray_primitives() -> None:
    # segment x = 2 across the +x ray: hit at 2; behind the ray or parallel: no hit
    assert K.ray_segment(0.0, 0.0, 1.0, 0.0, 2.0, -1.0, 2.0, 1.0) == 2.0
    assert K.ray_segment(0.0, 0.0, -1.0, 0.0, 2.0, -1.0, 2.0, 1.0) == math.inf
    assert K.ray_segment(0.0, 0.0, 0.0, 1.0, 2.0, -1.0, 2.0, 1.0) == math.inf
    # disc of radius 1 at (3, 0): front face at 2; from inside: 0; pointing away: miss
    assert K.ray_circle(0.0, 0.0, 1.0, 0.0, 3.0, 0.0, 1.0) == 2.0
    assert K.ray_circle(3.0, 0.5, 1.0, 0.0, 3.0, 0.0, 1.0) == 0.0
    assert K.ray_circle(0.0, 0.0, -1.0, 0.0, 3.0, 0.0, 1.0) == math.inf


def test_clearance_batch_is_capped_at_reach() -> None:
    world = World(obstacles=(Circle((5.0, 0.0), 1.0),))
    pts = np.array([[0.0, 0.0], [3.0, 0.0]])
    assert K.clearance_batch(pts, world) == pytest.approx([4.0, 1.0])
    assert K.clearance_batch(pts, world, reach=2.0) == pytest.approx([2.0, 1.0])


def test_add_noise_clips_and_leaves_no_return_at_range_max() -> None:
    lo, hi = 0.06, 4.0
    true = np.array([[0.0, 0.05, 1.0, hi - 1e-9, hi, hi]])
    table = np.array([0.0, 0.0, 0.5, 10.0, -10.0, 0.0])
    out = np.empty_like(true)
    robot = K.RobotState(
        np.zeros((1, 3)), out, true, np.zeros(1), np.zeros(1, dtype=np.bool_), np.zeros(1)
    )
    K.add_noise(0, robot, K.LidarParams(np.zeros((3, 6)), lo, hi, 0.1, table), 0)
    # 0 and 0.05 clip up to range_min, 1.0 gets + 0.05, a return near max clips down,
    # and beams with no return (true range = range_max) stay at range_max, noise or not
    assert out[0].tolist() == [lo, lo, 1.05, hi, hi, hi]
    assert robot.min_range[0] == lo  # the scan's minimum, kept beside it


def sim_in(world: World, num: int, noise_std: float = 0.0) -> BatchSim:
    sim = BatchSim(num, RobotConfig(), LidarConfig(noise_std=noise_std))
    for i in range(num):
        sim.set_world(i, world)
    return sim


def test_batch_sim_step_moves_by_integrate_arc_and_rescans() -> None:
    world = World(obstacles=(Box((1.2, 0.0), (0.5, 4.0)),), bounds=(-5.0, -5.0, 5.0, 5.0))
    sim = sim_in(world, 5)
    sim.pose[:] = [0.5, -0.5, 0.3]
    actions = np.arange(5)
    sim.step(actions, None)
    table = RobotConfig().action_array
    for i, a in enumerate(actions):
        expected = K.integrate_arc(0.5, -0.5, 0.3, table[a, 0], table[a, 1], 0.2)
        assert tuple(sim.pose[i]) == expected
        ref = K.scan_world(world, sim.pose[i], sim.angles, sim.lidar.range_max)[0]
        assert np.array_equal(sim.true_scan[i], ref)
        clearance = world.clearance(sim.pose[i, :2])[0] - sim.robot.radius
        assert sim.clearance[i] == pytest.approx(min(clearance, K.CLEARANCE_CAP), abs=1e-12)


def test_batch_sim_serial_and_parallel_kernels_agree() -> None:
    world = World(obstacles=(Circle((1.5, 0.2), 0.4),), bounds=(-3.0, -3.0, 3.0, 3.0))
    n = 2 * K.PARALLEL_MIN
    rng = np.random.default_rng(3)
    big, small = sim_in(world, n), sim_in(world, 1)
    big.parallel = True  # n >= PARALLEL_MIN: big steps with the threaded kernel, small serially
    start = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-3, 3, n)])
    acts = rng.integers(5, size=(10, n))
    big.pose[:] = start
    for a in acts:
        big.step(a, None)
    for i in range(n):
        small.pose[0] = start[i]
        for a in acts[:, i]:
            small.step(np.array([a]), None)
        assert np.array_equal(small.pose[0], big.pose[i])
        assert np.array_equal(small.true_scan[0], big.true_scan[i])
        assert small.clearance[0] == big.clearance[i]


@pytest.mark.parametrize("parallel", [False, True])
def test_batch_sim_step_picks_the_kernel_it_says(
    parallel: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    world = World(bounds=(-3.0, -3.0, 3.0, 3.0))
    sim = sim_in(world, K.PARALLEL_MIN)
    sim.parallel = parallel
    ran: list[str] = []
    for name in ("step_serial", "step_parallel"):
        kernel = getattr(K, name)
        monkeypatch.setattr(K, name, lambda *a, _k=kernel, _n=name: (ran.append(_n), _k(*a)))
    sim.step(np.zeros(K.PARALLEL_MIN, dtype=np.int64), None)
    assert ran == ["step_parallel" if parallel else "step_serial"]
    assert np.all(sim.pose[:, 0] > 0.0)  # the kernel that ran moved every robot


def test_step_parallel_matches_step_serial_with_noise_and_inactive_robots() -> None:
    world = World(
        obstacles=(Circle((1.5, 0.2), 0.4), Box((-1.0, 1.0), (0.6, 0.3), 0.4)),
        bounds=(-3.0, -3.0, 3.0, 3.0),
    )
    n = 3 * K.PARALLEL_MIN
    rng = np.random.default_rng(5)
    serial, threaded = sim_in(world, n, noise_std=0.05), sim_in(world, n, noise_std=0.05)
    start = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-3, 3, n)])
    for sim in (serial, threaded):
        sim.seed_noise(np.random.default_rng(9))
        sim.pose[:] = start
    for _ in range(20):
        acts = rng.integers(5, size=n)
        active = rng.random(n) < 0.8
        off = serial.noise_offsets(n, rng)
        K.step_serial(acts, active, off, *serial.kernel_args)
        K.step_parallel(acts, active, off, *threaded.kernel_args)
    for name in ("pose", "scan", "true_scan", "clearance", "collided", "min_range"):
        assert np.array_equal(getattr(serial, name), getattr(threaded, name)), name
    assert not np.array_equal(serial.pose, start)


@pytest.mark.parametrize(
    "actions", [np.array([0, 5]), np.array([-1, 0]), np.array([0.0, 1.0]), [0]]
)
def test_batch_sim_rejects_bad_actions(actions: object) -> None:
    sim = sim_in(World(), 2)
    with pytest.raises(ValueError, match="actions"):
        sim.step(actions, None)  # type: ignore[arg-type]


def test_batch_sim_noise_needs_a_generator() -> None:
    sim = sim_in(World(), 1, noise_std=0.01)
    with pytest.raises(ValueError, match="Generator"):
        sim.step(np.array([0]), None)


def test_world_to_grid_is_the_maps_own_transform() -> None:
    """The kernels' one world -> grid transform (ray_grid, grid_distance) agrees with the
    OccupancyGrid's numpy one on a rotated, shifted map, and so picks the same cells."""
    from daac.sim.kernels.geometry import world_to_grid
    from daac.sim.kernels.queries import grid_arrays
    from daac.sim.occupancy import OccupancyGrid

    rng = np.random.default_rng(0)
    occ = rng.random((40, 60)) < 0.2
    grid = OccupancyGrid(occ, resolution=0.05, origin=(-1.3, 0.7, 0.6))
    _, gmeta = grid_arrays(grid)
    pts = rng.uniform(-3, 3, (500, 2))
    want = grid._to_grid(pts) / grid.resolution
    got = np.array([world_to_grid(x, y, gmeta) for x, y in pts])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    j, i = np.floor(got[:, 0]).astype(int), np.floor(got[:, 1]).astype(int)
    inside = (j >= 0) & (j < 60) & (i >= 0) & (i < 40)
    hit = np.zeros(len(pts), bool)
    hit[inside] = occ[i[inside], j[inside]]
    np.testing.assert_array_equal(hit, grid.occupied_at(pts))
