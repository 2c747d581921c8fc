"""Worlds drawn ahead (daac.sim.world_pool) and the flood fill behind cluttered worlds."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
import pytest

import daac.envs  # noqa: F401  (registers the ids)
from daac.envs import AVOID_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError
from daac.sim.builtin import load_scenario
from daac.sim.procedural import reaches
from daac.sim.world_pool import WorldPool


def _bfs(free: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> bool:
    """The breadth-first search cluttered worlds used before the numba flood fill."""
    if not (free[s] and free[g]):
        return False
    seen = np.zeros_like(free)
    seen[s] = True
    q = deque([s])
    while q:
        r, c = q.popleft()
        if (r, c) == g:
            return True
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            rr, cc = r + dr, c + dc
            inside = 0 <= rr < free.shape[0] and 0 <= cc < free.shape[1]
            if inside and free[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                q.append((rr, cc))
    return False


def test_flood_fill_agrees_with_breadth_first_search() -> None:
    rng = np.random.default_rng(7)
    answers = set()
    for density in (0.3, 0.4, 0.45, 0.5, 0.6):
        for _ in range(60):
            free = rng.random((23, 31)) > density
            s = (int(rng.integers(23)), int(rng.integers(31)))
            g = (int(rng.integers(23)), int(rng.integers(31)))
            want = _bfs(free, s, g)
            answers.add(want)
            assert reaches(free, *s, *g) == want
    assert answers == {True, False}  # both outcomes were exercised


def _sig(ep: object) -> str:
    return repr(ep)


@pytest.mark.parametrize("name", ["cluttered", "training-worlds"])
def test_pool_gives_the_same_worlds_as_drawing_in_place(name: str) -> None:
    sc = load_scenario(name)
    direct = [_sig(sc.episode(k, np.random.default_rng([123, k]))) for k in range(12)]
    for depth in (0, 1, 5):
        pool = WorldPool(sc, 123, depth)
        try:
            got = [_sig(e) for e in pool.take(5)] + [_sig(e) for e in pool.take(7)]
        finally:
            pool.close()
        assert got == direct, f"depth {depth}"
    assert len(set(direct)) == len(direct)  # really different worlds


def _trajectory(pool: int, seed: int, steps: int = 150) -> list[np.ndarray]:
    env = gym.make_vec(
        AVOID_ENV_ID,
        num_envs=6,
        vectorization_mode="vector_entry_point",
        scenario="cluttered",
        world_pool=pool,
    )
    try:
        obs, _ = env.reset(seed=seed)
        acts = np.random.default_rng(0).integers(0, 5, size=(steps, 6))
        out = [obs.copy()]
        ends = 0
        for a in acts:
            obs, _, te, tr, _ = env.step(a)
            ends += int(np.sum(te | tr))
            out.append(obs.copy())
        assert ends >= 6  # resets happened, so pooled worlds were used
        return out
    finally:
        env.close()


def test_vector_env_is_the_same_with_any_pool_depth() -> None:
    a, b = _trajectory(1, seed=5), _trajectory(16, seed=5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = _trajectory(16, seed=6)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_a_pool_for_a_scenario_without_draws_is_refused() -> None:
    with pytest.raises(DaacInputError, match="world_pool"):
        gym.make_vec(
            AVOID_ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", world_pool=8
        )
    with pytest.raises(DaacInputError, match="world_pool"):
        gym.make_vec(
            NAV_ENV_ID,
            num_envs=2,
            vectorization_mode="vector_entry_point",
            scenario="open-corner",
            world_pool=8,
        )
