"""Waypoint-seeking exploration for Avoidance training (not in the paper).

An Avoidance network trained on its own wandering sees obstacles mostly from
the side: its greedy policy steers for open space early. Composed with a Goal
network (eqs. 14-17), the robot instead drives *at* obstacles that stand
between it and the goal, and the Avoidance network must act in states it
rarely visited in training. ``seek_prob`` makes part of the behaviour policy a
Goal network heading for random waypoints, so those head-on approaches fill the
replay too. Q-learning is off-policy: the targets (eq. 7) still bootstrap on
the greedy Avoidance action, so what is learned is the Avoidance skill's own
value, only over a wider state distribution. Reward, termination and network
are unchanged.
"""

from __future__ import annotations

import numpy as np
import torch

from daac.agents.networks import DuelingNet


def goal_obs(pose: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """(d_g, phi_g) of each waypoint in its robot's frame, as the Goal network reads them."""
    dx = waypoints[:, 0] - pose[:, 0]
    dy = waypoints[:, 1] - pose[:, 1]
    phi = np.arctan2(dy, dx) - pose[:, 2]
    phi = (phi + np.pi) % (2.0 * np.pi) - np.pi
    return np.stack([np.hypot(dx, dy), phi], axis=1)


class WaypointSeeker:
    """A trained Goal network driving N robots towards random waypoints.

    Args:
        goal_net: the Goal network (input (d_g, phi_g)).
        half_extent: waypoints are uniform in the square [-h, h]^2 (metres).
        reach: a robot within this distance of its waypoint gets a new one (metres).
    """

    def __init__(self, goal_net: DuelingNet, half_extent: float, reach: float) -> None:
        self.net = goal_net.eval()
        self.half_extent = half_extent
        self.reach = reach
        self.waypoints = np.zeros((0, 2))

    def reset(self, num: int, rng: np.random.Generator) -> None:
        """Fresh waypoints for ``num`` robots."""
        self.waypoints = rng.uniform(-self.half_extent, self.half_extent, size=(num, 2))

    def actions(self, pose: np.ndarray) -> np.ndarray:
        """The Goal network's greedy action per robot at ``pose`` (N, 3)."""
        with torch.inference_mode():
            x = torch.as_tensor(goal_obs(pose, self.waypoints), dtype=torch.float32)
            return self.net(x).argmax(dim=1).numpy()

    def update(self, pose: np.ndarray, done: np.ndarray, rng: np.random.Generator) -> None:
        """Redraw the waypoints that were reached, and those of episodes that ended."""
        d = np.hypot(*(self.waypoints - pose[:, :2]).T)
        renew = np.flatnonzero((d <= self.reach) | done)
        if len(renew):
            self.waypoints[renew] = rng.uniform(
                -self.half_extent, self.half_extent, size=(len(renew), 2)
            )
