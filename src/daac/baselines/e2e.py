"""The end-to-end baseline: one dueling DQN trained directly on ``daac/Navigation-v0``.

This is the single "double-task" agent the paper argues is hard to train
(section 1): it sees the scan and the goal together and learns both skills
from one combined reward (``daac.envs.rewards.reward_navigation``).
"""

from __future__ import annotations

import numpy as np
import torch

from daac.agents.networks import DuelingNet
from daac.runtime.inputs import observation_batch, observation_fields, robot_count


class E2EPolicy:
    """Greedy actions of a trained :class:`~daac.agents.networks.NavNet`."""

    name = "e2e"

    def __init__(self, model: DuelingNet) -> None:
        self.model = model.eval()
        self.last: dict[str, np.ndarray] = {}
        self.actions: tuple[tuple[float, float], ...] | None = None  # its robot's (v, w) table
        self.weights: dict[str, str] = {}  # network -> sha256 of its weights (provenance)

    def reset(self, num: int) -> None:
        robot_count(num)  # stateless, but -1 robots is still a mistake
        self.last = {}

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Greedy actions (N,) for scans (N, beams) and goals (N, 2), checked as the
        composer checks them (a NaN scan would otherwise be action 0 without a word)."""
        beams = getattr(self.model, "beams", None)
        raw_scan, raw_goal = observation_fields(obs)
        scan, goal = observation_batch(raw_scan, raw_goal, beams=beams)
        with torch.inference_mode():
            x = {"scan": torch.as_tensor(scan), "goal": torch.as_tensor(goal)}
            q, v = self.model.q_and_v(x)
        self.last = {"v": v.numpy().astype(np.float64), "q": q.numpy().astype(np.float64)}
        return q.argmax(dim=1).numpy().astype(np.int64)
