"""Shared test helpers: scripted Policies (straight ahead; a scan-blind goal-seeker); a walk;
random runtime inputs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np


class Straight:
    """Drives straight ahead whatever it sees (index 0 of Table 1); reads only the scan's length."""

    name = "straight"

    def __init__(self) -> None:
        self.last: dict[str, np.ndarray] = {}

    def reset(self, num: int) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.zeros(len(obs["scan"]), dtype=np.int64)


class Seeker:
    """Sharp turn towards the goal bearing beyond 0.3 rad, else straight."""

    name = "seeker"

    def __init__(self) -> None:
        self.last: dict[str, np.ndarray] = {}

    def reset(self, num: int) -> None:
        self.last = {}

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        phi = obs["goal"][:, 1]
        self.last = {"phi": phi.copy()}  # an explanation array, as DAAC leaves lam and v_o
        return np.select([phi > 0.3, phi < -0.3], [3, 4], 0).astype(np.int64)


Step = tuple[int, float, bool, dict[str, Any]]  # action, reward, terminated, info


def random_walk(env: Any, steps: int, seed: int) -> Iterator[Step]:
    """``steps`` uniformly random actions in a reset single env: (action, reward, done, info).

    The env is reset whenever an episode ends (terminated or truncated).
    """
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        a = int(rng.integers(env.action_space.n))
        _, reward, terminated, truncated, info = env.step(a)
        yield a, float(reward), terminated, info
        if terminated or truncated:
            env.reset()


def random_obs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random 108-beam scans (a quarter with every beam within 0.6 m: close obstacles,
    high lambda) and goals (d_g, phi_g), float32, for the runtime's parity tests."""
    rng = np.random.default_rng(seed)
    scan = rng.uniform(0.06, 4.0, (n, 108)).astype(np.float32)
    scan[: n // 4] = rng.uniform(0.06, 0.6, (n // 4, 108))
    goal = np.column_stack([rng.uniform(0, 6, n), rng.uniform(-np.pi, np.pi, n)])
    return scan, goal.astype(np.float32)
