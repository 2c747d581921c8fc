"""Shared test helper: a scripted goal-seeker Policy that ignores the scan."""

from __future__ import annotations

import numpy as np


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
