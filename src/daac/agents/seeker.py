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
are unchanged. (``seek_target: composed``, :mod:`daac.agents.partner`, changes
the targets too: the seeking steps and the bootstrap become DAAC's action.)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from daac.agents.networks import DuelingNet
from daac.errors import DaacInputError
from daac.sim import constants as C


def poses(infos: Mapping[str, Any], n: int, env_id: str = "the env") -> np.ndarray:
    """The (n, 3) robot poses an env step reports (waypoint seeking needs them)."""
    if "pose" not in infos:
        raise DaacInputError(
            f"{env_id} reports no info['pose']",
            field="seek_prob",
            expected="0 for environments without poses (seeking needs them)",
        )
    return np.asarray(infos["pose"], dtype=np.float64).reshape(n, 3)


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

    def q_values(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Goal network's Q-values (N, K) for each robot's waypoint, and its distance (N,).

        What a composed robot heading for the waypoint fuses (``daac.agents.partner``).
        """
        obs = goal_obs(pose, self.waypoints)
        with torch.inference_mode():
            q = self.net(torch.as_tensor(obs, dtype=torch.float32)).numpy()
        return q, obs[:, 0]

    def update(self, pose: np.ndarray, done: np.ndarray, rng: np.random.Generator) -> None:
        """Redraw the waypoints that were reached, and those of episodes that ended."""
        d = np.hypot(*(self.waypoints - pose[:, :2]).T)
        renew = np.flatnonzero((d <= self.reach) | done)
        if len(renew):
            self.waypoints[renew] = rng.uniform(
                -self.half_extent, self.half_extent, size=(len(renew), 2)
            )


def load_seeker(name: str, env_actions: Any, half_extent: float, reach: float) -> WaypointSeeker:
    """The seeker driving the shipped Goal network ``name`` in an env of ``env_actions``.

    Raises:
        DaacInputError: (``seek_weights``) ``name`` is not a Goal network, or its actions
            are not the first ones of the env's (K, 2) table, so its picks would be other
            moves, or none, in the env.
    """
    from daac.agents.pretrained import load_weights

    net, meta = load_weights(name)
    if net.kind != "goal":
        raise DaacInputError(
            f"'{name}' is {'an' if net.kind[0] in 'aeiou' else 'a'} {net.kind} network",
            field="seek_weights",
            expected="a shipped Goal network",
        )
    own = np.asarray(meta.get("actions") or C.ACTIONS, dtype=np.float64).reshape(-1, 2)
    env = np.asarray(env_actions, dtype=np.float64)
    if env.ndim != 2 or env.shape[1] != 2:
        raise DaacInputError(
            "the env has no (v, w) action table", field="seek_prob", expected="0 off daac envs"
        )
    if len(own) > len(env) or not np.allclose(own, env[: len(own)], atol=1e-9):
        raise DaacInputError(
            f"the Goal network '{name}' drives {own.tolist()}, which do not begin the env's"
            f" actions {env.tolist()}",
            field="seek_weights",
            expected="a Goal network whose actions are the env's first ones ('goal': Table 1,"
            " the first five of spin-stop too)",
        )
    return WaypointSeeker(net, half_extent, reach)
