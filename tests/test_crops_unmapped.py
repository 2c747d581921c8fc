"""Map crops with clutter the maps lack (`crops-unmapped`), the `partner-crops` mixture and
the recipe that trains in it (session 21)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

from daac.agents.config import PRESETS
from daac.envs import AVOID_ENV_ID
from daac.sim.builtin import MIXABLE, Mixture, load_scenario
from daac.sim.training_worlds import TrainingWorldsConfig, training_world
from daac.sim.unmapped import UNMAPPED_DENSITY, UnmappedConfig, enclosing_disc
from daac.sim.world import World

RADIUS = 0.177


def test_crops_carry_clutter_with_every_gap_wider_than_the_robot() -> None:
    sc = load_scenario("crops-unmapped")
    gap = 2 * RADIUS + UnmappedConfig().wall_gap
    counts = []
    for k in range(12):
        ep = sc.episode(k, np.random.default_rng([3, k]))
        clutter = ep.world.obstacles
        counts.append(len(clutter))
        walls = World(edges=ep.world.edges)
        for o in clutter:
            c, reach = enclosing_disc(o)
            # the cell-centre lattice puts a centre at most res / sqrt(2) off its cell's
            assert walls.clearance(c[None])[0] >= reach + gap - 0.05 * math.sqrt(0.5) - 1e-9
        for a, b in itertools.combinations(clutter, 2):
            (ca, ra), (cb, rb) = enclosing_disc(a), enclosing_disc(b)
            assert math.dist(ca, cb) >= ra + rb + gap - 1e-9
        start = np.array([ep.start[:2]])
        assert ep.world.clearance(start)[0] > RADIUS + 0.3  # clear of walls and clutter
        assert ep.goals == ()
    assert sum(counts) > 12  # clutter on most crops (about 0.2 per m^2 of ~15 m^2 free)


def test_the_crops_are_the_seed_s_and_zero_clutter_leaves_them_as_they_were() -> None:
    sc = load_scenario("crops-unmapped")
    a, b = (sc.episode(4, np.random.default_rng(11)) for _ in range(2))
    assert a.world == b.world and a.start == b.start
    bare = TrainingWorldsConfig(weights=(0, 0, 0, 0, 0, 1))
    world, _, family = training_world(bare, np.random.default_rng(11))
    assert family == "map-crop" and world.obstacles == ()  # crops alone hold no shapes
    dense = TrainingWorldsConfig(weights=(0, 0, 0, 0, 0, 1), crop_clutter=UNMAPPED_DENSITY)
    cluttered, _, _ = training_world(dense, np.random.default_rng(11))
    assert cluttered.edges == world.edges  # the same crop, then its clutter
    assert len(cluttered.obstacles) > 0


@pytest.mark.parametrize("bad", [-0.1, 3.0, float("nan")])
def test_a_crop_clutter_density_out_of_range_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="crop_clutter"):
        TrainingWorldsConfig(crop_clutter=bad)


def test_partner_crops_is_two_thirds_rooms_one_third_cluttered_crops() -> None:
    sc = load_scenario("partner-crops")
    assert isinstance(sc, Mixture) and sc.name == "partner-crops"
    assert sc.parts == ("cluttered-dense", "crops-unmapped") and "crops-unmapped" in MIXABLE
    np.testing.assert_allclose(sc.probabilities, [2 / 3, 1 / 3])
    assert sc.max_goals == 0
    crops = sum(
        bool(sc.episode(k, np.random.default_rng([7, k])).world.edges) for k in range(60)
    )  # only the crops are made of bare edges
    assert 10 <= crops <= 30


def test_the_recipe_trains_in_partner_crops_with_the_berth() -> None:
    cfg, berth = PRESETS["fast_avoid_partner_berth_crops"], PRESETS["fast_avoid_partner_berth"]
    assert cfg.env_kwargs["scenario"] == "partner-crops"
    assert {k: v for k, v in cfg.env_kwargs.items() if k != "scenario"} == {
        k: v for k, v in berth.env_kwargs.items() if k != "scenario"
    }
    env = gym.make(AVOID_ENV_ID, **cfg.env_kwargs)
    try:
        env.reset(seed=0)
        for _ in range(30):
            _, _, term, trunc, _ = env.step(2)
            if term or trunc:
                env.reset()
    finally:
        env.close()


def test_a_picture_draws_bare_edges_beside_shapes() -> None:
    """A crop with a box on it: the crop's edges are drawn too (they were skipped
    whenever the world held a shape)."""
    from matplotlib.figure import Figure

    from daac.envs.render import draw_world
    from daac.sim.world import Box

    ax = Figure().add_subplot()
    draw_world(ax, World(obstacles=(Box((0.0, 0.0), (0.2, 0.2), 0.0),), edges=((1, 2, 3, 2),)))
    drawn = [(tuple(line.get_xdata()), tuple(line.get_ydata())) for line in ax.lines]
    assert ((1.0, 3.0), (2.0, 2.0)) in drawn


def test_rule_2_trains_half_and_half_otherwise_as_rule_1() -> None:
    sc = load_scenario("partner-crops-half")
    assert isinstance(sc, Mixture) and sc.parts == ("cluttered-dense", "crops-unmapped")
    np.testing.assert_allclose(sc.probabilities, [0.5, 0.5])
    half, third = (
        PRESETS["fast_avoid_partner_crops_half"],
        PRESETS["fast_avoid_partner_berth_crops"],
    )
    assert half.env_kwargs == {**third.env_kwargs, "scenario": "partner-crops-half"}
    assert dataclasses.replace(half, env_kwargs=third.env_kwargs) == third


def test_session_22s_long_lidar_recipe_is_rule_1s_on_a_3_m_lidar() -> None:
    """``fast_avoid_partner_crops_long``: partner-crops' recipe, its lidar cut at 3 m, not
    eq. (18)'s 2 m; its env's scans then read up to 3 m."""
    long, third = (
        PRESETS["fast_avoid_partner_crops_long"],
        PRESETS["fast_avoid_partner_berth_crops"],
    )
    assert third.env_kwargs["lidar_range"] == 2.0
    assert long.env_kwargs == {**third.env_kwargs, "lidar_range": 3.0}
    assert dataclasses.replace(long, env_kwargs=third.env_kwargs) == third
    env = gym.make(AVOID_ENV_ID, **long.env_kwargs)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.high.max() == pytest.approx(3.0)
        assert obs.max() <= 3.0 + 1e-6
    finally:
        env.close()
