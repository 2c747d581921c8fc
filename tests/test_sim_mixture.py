"""The `partner-worlds` mixture (daac.sim.builtin.Mixture): its draws, errors and env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from daac.envs import AVOID_ENV_ID
from daac.errors import DaacInputError
from daac.sim.builtin import Mixture, load_scenario
from daac.sim.world_pool import WorldPool


def _kind(ep: object) -> str:
    """cluttered-dense episodes have a goal; training-worlds episodes have none."""
    return "room" if len(ep.goals) else "worlds"  # type: ignore[attr-defined]


def test_episodes_are_the_parts_draws_from_one_generator() -> None:
    sc = load_scenario("partner-worlds")
    assert isinstance(sc, Mixture) and sc.max_goals == 1 and sc.max_steps_per_goal == 500
    room, worlds = load_scenario("cluttered-dense"), load_scenario("training-worlds")
    kinds = []
    for k in range(40):
        rng, twin = np.random.default_rng([5, k]), np.random.default_rng([5, k])
        ep = sc.episode(k, rng)
        part = room if int(twin.choice(2, p=[0.5, 0.5])) == 0 else worlds
        assert repr(ep) == repr(part.episode(k, twin))  # the part's own draw, same stream
        kinds.append(_kind(ep))
    assert 10 <= kinds.count("room") <= 30  # both halves, about equally


def test_weights_choose_the_parts() -> None:
    only_rooms = Mixture(weights=(1.0, 0.0))
    eps = [only_rooms.episode(k, np.random.default_rng([9, k])) for k in range(12)]
    assert {_kind(e) for e in eps} == {"room"}
    mostly_worlds = Mixture(weights=(1.0, 9.0))
    eps = [mostly_worlds.episode(k, np.random.default_rng([9, k])) for k in range(60)]
    assert sum(_kind(e) == "worlds" for e in eps) >= 45


@pytest.mark.parametrize(
    ("kw", "field", "said"),
    [
        ({"parts": ("cluttered-dens", "training-worlds")}, "parts", "did you mean"),
        ({"parts": ("turtlebot3-world",), "weights": (1.0,)}, "parts", "occupancy map"),
        ({"weights": (1.0,)}, "weights", "one weight per part"),
        ({"weights": (1.0, float("nan"))}, "weights", "finite"),
        ({"weights": (0.0, 0.0)}, "weights", "some > 0"),
        ({"parts": (), "weights": ()}, "parts", "at least one scenario"),
    ],
)
def test_bad_mixtures_get_one_clear_error(kw: dict, field: str, said: str) -> None:
    with pytest.raises(DaacInputError) as e:
        Mixture(**kw)
    assert e.value.field == field and said in str(e.value)


def test_the_pool_draws_the_same_mixture() -> None:
    sc = load_scenario("partner-worlds")
    direct = [repr(sc.episode(k, np.random.default_rng([3, k]))) for k in range(8)]
    pool = WorldPool(sc, 3, 2)
    try:
        assert [repr(e) for e in pool.take(8)] == direct
    finally:
        pool.close()


def test_the_avoidance_env_runs_in_the_mixture() -> None:
    env = gym.make_vec(
        AVOID_ENV_ID,
        num_envs=4,
        vectorization_mode="vector_entry_point",
        scenario="partner-worlds",
        lidar_range=2.0,
        world_pool=2,
    )
    try:
        obs, _ = env.reset(seed=0)
        assert obs.shape == (4, 108) and obs.max() <= 2.0
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(300):
            obs, _r, term, trunc, _ = env.step(rng.integers(5, size=4))
            ends += int((term | trunc).sum())
        assert ends > 0 and np.isfinite(obs).all()
    finally:
        env.close()
