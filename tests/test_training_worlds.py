"""The Avoidance training-world generator: every family, map crops, the scenario and env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import daac.envs  # noqa: F401  (registers the ids)
from daac.sim.builtin import load_scenario
from daac.sim.training_worlds import (
    FAMILIES,
    TrainingWorldsConfig,
    crop_map,
    grid_segments,
    training_world,
)


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_draws_a_world_with_a_clear_start(family: str) -> None:
    cfg = TrainingWorldsConfig()
    rng = np.random.default_rng(3)
    for _ in range(5):
        world, start, fam = training_world(cfg, rng, family)
        assert fam == family
        assert len(world.segments) >= 4  # at least the enclosing walls
        clear = world.clearance(np.array([start[:2]]))[0]
        assert clear > cfg.robot_radius + cfg.spawn_clear
        assert np.all(np.abs(start[:2]) < 5.0)  # centred on the origin


def test_families_follow_the_weights_and_the_seed() -> None:
    only = TrainingWorldsConfig(weights=(0, 0, 0, 0, 1, 0))
    rng = np.random.default_rng(0)
    assert {training_world(only, rng)[2] for _ in range(10)} == {"u-shapes"}
    a = training_world(TrainingWorldsConfig(), np.random.default_rng(9))
    b = training_world(TrainingWorldsConfig(), np.random.default_rng(9))
    np.testing.assert_array_equal(a[0].segments, b[0].segments)
    assert a[1] == b[1]
    with pytest.raises(ValueError, match="weights"):
        TrainingWorldsConfig(weights=(1.0, 1.0))


def test_grid_segments_trace_the_occupied_cells_boundary() -> None:
    occ = np.zeros((6, 7), dtype=bool)
    occ[1:3, 1:4] = True  # a 3 x 2 block: perimeter 10 cells
    occ[4, 5] = True  # a single cell: perimeter 4
    segs = grid_segments(occ, 0.5, (1.0, -1.0))
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]).sum()
    assert length == pytest.approx(14 * 0.5)
    assert len(segs) == 4 + 4  # merged runs: one segment per side
    assert segs[:, [0, 2]].min() == pytest.approx(1.0 + 0.5)
    assert segs[:, [1, 3]].min() == pytest.approx(-1.0 + 0.5)


@pytest.mark.parametrize("name", ["turtlebot3_world", "bookstore"])
def test_a_map_crop_is_the_map_moved_and_rotated(name: str) -> None:
    """Clearance in the crop equals clearance on the map at the same (moved) points,
    wherever the nearest wall is closer than the window's edge."""
    from daac.sim.occupancy import builtin_map_path, load_ros_map
    from daac.sim.world import World

    grid = load_ros_map(builtin_map_path(name))
    rng = np.random.default_rng(2)
    free = grid.free_points(0)
    centre = free[rng.integers(len(free))]
    angle = 0.7
    crop, pts = crop_map(grid, centre, angle, 3.5)
    assert len(pts) > 100
    c, s = np.cos(angle), np.sin(angle)
    back = pts @ np.array([[c, -s], [s, c]]) + centre  # crop frame -> map frame
    d_map = World(grid=grid).clearance(back)
    d_crop = crop.clearance(pts)
    edge = 3.5 - np.abs(pts @ np.array([[c, -s], [s, c]])).max(axis=1)  # to the window edge
    inside = d_map < edge - 0.06
    assert inside.sum() > 50
    np.testing.assert_allclose(d_crop[inside], d_map[inside], atol=1e-6)


def test_training_worlds_scenario_runs_the_avoidance_env() -> None:
    sc = load_scenario("training-worlds")
    assert sc.max_goals == 0 and sc.max_steps_per_goal == 500
    env = gym.make_vec(
        "daac/ObstacleAvoidance-v0",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        scenario="training-worlds",
        lidar_range=2.0,
    )
    random_walk(env, 200)
    env.close()


def random_walk(env: gym.vector.VectorEnv, steps: int) -> None:
    """Reset a 4-robot avoidance env on a 2 m lidar and drive it at random for ``steps``:
    episodes must end and every scan stay finite (also test_sim_mixture's)."""
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 108) and obs.max() <= 2.0
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(steps):
        obs, _r, term, trunc, _ = env.step(rng.integers(5, size=4))
        ends += int((term | trunc).sum())
    assert ends > 0 and np.isfinite(obs).all()
