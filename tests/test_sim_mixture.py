"""The `partner-worlds` mixture (daac.sim.builtin.Mixture): its draws, errors and env."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from daac.envs import AVOID_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError
from daac.sim.builtin import GENERATED, MIXABLE, Mixture, load_scenario
from daac.sim.world_pool import WorldPool
from test_training_worlds import random_walk

ROOM, WORLDS = load_scenario("cluttered-dense"), load_scenario("training-worlds")


def _part(k: int, seed: int = 5) -> tuple[int, str]:
    """Which part the default mixture's episode k of ``seed`` comes from, and that part's
    own draw (goals dropped) from the same stream."""
    twin = np.random.default_rng([seed, k])
    j = int(twin.choice(2, p=[0.5, 0.5]))
    ep = (ROOM, WORLDS)[j].episode(k, twin)
    return j, repr(dataclasses.replace(ep, goals=()))


def test_episodes_are_the_parts_draws_from_one_generator_without_goals() -> None:
    sc = load_scenario("partner-worlds")
    assert isinstance(sc, Mixture) and sc.max_goals == 0 and sc.max_steps_per_goal == 500
    kinds = []
    for k in range(40):
        ep = sc.episode(k, np.random.default_rng([5, k]))
        j, want = _part(k)
        assert repr(ep) == want and ep.goals == ()
        kinds.append(j)
    assert 10 <= kinds.count(0) <= 30  # both halves, about equally


def test_weights_choose_the_parts_and_goals_stay_when_every_part_has_them() -> None:
    only_rooms = Mixture(weights=(1.0, 0.0))
    for k in range(8):
        ep = only_rooms.episode(k, np.random.default_rng([9, k]))
        assert repr(ep) == repr(dataclasses.replace(ROOM.episode(k, _after_choice(9, k)), goals=()))
    rooms = Mixture(parts=("cluttered", "cluttered-dense"), weights=(1.0, 1.0))
    assert rooms.max_goals == 1
    assert all(len(rooms.episode(k, np.random.default_rng([9, k])).goals) == 1 for k in range(6))
    mostly_worlds = Mixture(weights=(1.0, 9.0))
    picks = [int(np.random.default_rng([9, k]).choice(2, p=[0.1, 0.9])) for k in range(60)]
    eps = [repr(mostly_worlds.episode(k, np.random.default_rng([9, k]))) for k in range(60)]
    assert sum(picks) >= 45
    for k in (i for i, p in enumerate(picks) if p == 1):
        want = WORLDS.episode(k, _after_choice(9, k, p=[0.1, 0.9]))
        assert eps[k] == repr(want)


def _after_choice(seed: int, k: int, p: list[float] | None = None) -> np.random.Generator:
    rng = np.random.default_rng([seed, k])
    rng.choice(2, p=p or [1.0, 0.0])
    return rng


def test_every_mixable_part_is_map_free_and_generated() -> None:
    for name in MIXABLE:
        assert name in GENERATED and GENERATED[name]().grid is None


@pytest.mark.parametrize(
    ("kw", "field", "said"),
    [
        ({"parts": ("cluttered-dens", "training-worlds")}, "parts", "did you mean"),
        ({"parts": ("turtlebot3-world",), "weights": (1.0,)}, "parts", "cannot be mixed"),
        ({"parts": ("partner-worlds",), "weights": (1.0,)}, "parts", "cannot be mixed"),
        ({"parts": "cluttered-dense", "weights": (1.0,)}, "parts", "a list of scenario names"),
        ({"parts": (), "weights": ()}, "parts", "at least one"),
        ({"weights": (1.0,)}, "weights", "one number per part"),
        ({"weights": ("a", "b")}, "weights", "one number per part"),
        ({"weights": "11"}, "weights", "one number per part"),
        ({"weights": (1.0, float("nan"))}, "weights", "finite"),
        ({"weights": (0.0, 0.0)}, "weights", "some > 0"),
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


def test_the_avoidance_env_runs_both_parts_and_goal_tasks_refuse_it() -> None:
    env = gym.make_vec(
        AVOID_ENV_ID,
        num_envs=4,
        vectorization_mode="vector_entry_point",
        scenario="partner-worlds",
        lidar_range=2.0,
        world_pool=2,
    )
    try:
        random_walk(env, 300)
        taken = env.unwrapped._pool.taken  # type: ignore[attr-defined]
        kinds = {_part(k, env.unwrapped._pool.seed)[0] for k in range(taken)}  # type: ignore[attr-defined]
        assert kinds == {0, 1}  # rooms and training worlds both ran
    finally:
        env.close()
    with pytest.raises(DaacInputError, match="no goals"):
        gym.make_vec(NAV_ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     scenario="partner-worlds").reset(seed=0)  # fmt: skip
