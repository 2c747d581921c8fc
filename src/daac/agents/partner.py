"""Composed targets: an Avoidance skill that learns its values as a DAAC partner (not in the paper).

The paper trains the Avoidance network alone, so ``Q_o(s, a)`` is the value of
taking ``a`` and then *avoiding greedily*. Composed (eqs. 14-17), the robot does
not avoid greedily: the Goal network pulls it on until lambda is large, and
most composed crashes happen with the Avoidance network nominally in control
(docs/RESULTS.md, "Why DAAC crashes"). With ``seek_target: composed`` the DQN
target bootstraps on the action the *composition* would take in ``s'``::

    a' = argmax_a [Q_g(s', a) + lambda(V_o(s'), d_g(s')) Q_o(s', a)]     (eqs. 15-17)
    y  = R + gamma^m (1 - d) Q_o_target(s', a')                           (eq. 7, n-step)

with the Goal network steering for the seeker's waypoint
(:mod:`daac.agents.seeker`), so ``Q_o`` and ``V_o`` become the values of the
composed robot, and lambda can rise where the composed robot, not the skill
alone, gets into trouble. The scan stays the network's only input; the Goal
network's Q-values and the waypoint distance of ``s'`` travel with each replay
row (a dict observation) and are read by the target only.

The composition rule here is a torch copy of :func:`daac.compose.rules.daac_lambda`
(the ``compose`` package is this one's tier and may not be imported);
tests/test_agents_partner.py checks that the two agree.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from daac.agents.networks import DuelingNet
from daac.agents.replay import Batch, ObsShape
from daac.agents.seeker import WaypointSeeker
from daac.runtime.rules import MAX_EXPONENT  # eq. (16)'s bound, as the composer's

SCAN, GOAL_Q, GOAL_D = "scan", "goal_q", "goal_d"
NO_GOAL: float = -1.0
"""``goal_d`` of a row whose successor's goal fields are not filled in: an episode's
final observation (the trainer's pose is already the next episode's start, so only
a truncated row, ~0.4% of the replay in session 11's runs, is affected; terminated
rows do not bootstrap) or an abandoned episode's. Its target bootstraps on the
greedy Avoidance action, as without ``seek_target: composed``."""


@dataclass(frozen=True)
class PartnerRule:
    """Eqs. (15)-(16) with the constants the composed robot will use (``partner_*``)."""

    k_d: float
    c_t: float
    d_close: float

    def lam(self, v_o: torch.Tensor, d_g: torch.Tensor) -> torch.Tensor:
        """lambda per row: 0 within ``d_close`` of the goal, else exp(-k_D (V_o - c_T))."""
        expo = torch.nan_to_num(-self.k_d * (v_o.double() - self.c_t), nan=MAX_EXPONENT)
        lam = torch.exp(expo.clamp(-MAX_EXPONENT, MAX_EXPONENT))
        return torch.where(d_g.double() <= self.d_close, torch.zeros_like(lam), lam)

    def actions(
        self, q_g: torch.Tensor, q_o: torch.Tensor, v_o: torch.Tensor, d_g: torch.Tensor
    ) -> torch.Tensor:
        """The composed robot's action per row, eq. (17)'s argmax (B,)."""
        fused = q_g.double() + self.lam(v_o, d_g).unsqueeze(1) * q_o.double()
        return fused.argmax(dim=1)


def stored_shape(scan_shape: tuple[int, ...], num_actions: int) -> ObsShape:
    """The replay's observation shape: the scan plus what the composed target reads."""
    return {SCAN: tuple(scan_shape), GOAL_Q: (num_actions,), GOAL_D: (1,)}


def stored_obs(scan: Any, goal_q: np.ndarray, goal_d: np.ndarray) -> dict[str, np.ndarray]:
    """One replay observation per robot: ``scan`` (N, ...), ``goal_q`` (N, K), ``goal_d`` (N,)."""
    return {
        SCAN: np.asarray(scan, dtype=np.float32),
        GOAL_Q: np.asarray(goal_q, dtype=np.float32),
        GOAL_D: np.asarray(goal_d, dtype=np.float32).reshape(-1, 1),
    }


def behaviour_actions(
    rule: PartnerRule,
    seeker: WaypointSeeker,
    model: DuelingNet,
    scan: np.ndarray,
    pose: np.ndarray,
    seek: np.ndarray,
) -> np.ndarray:
    """DAAC's action (the seeker's Goal network + ``model``) where ``seek``, the greedy
    Avoidance action elsewhere: the trainer's non-random actions (N,)."""
    q_g, d_g = seeker.q_values(pose)
    with torch.inference_mode():
        q_o, v_o = model.q_and_v(torch.as_tensor(scan, dtype=torch.float32))
        composed = rule.actions(torch.from_numpy(q_g), q_o, v_o, torch.from_numpy(d_g))
        greedy = q_o.argmax(dim=1)
    return np.where(seek, composed.numpy(), greedy.numpy())


def replay_obs(
    seeker: WaypointSeeker, pose: np.ndarray, scan: Any, known: np.ndarray | None, k: int
) -> dict[str, np.ndarray]:
    """``scan`` as the replay holds it: with the Goal network's Q (K = ``k`` actions) and
    waypoint distance at ``pose``; rows not ``known`` (all when None) get NO_GOAL."""
    n = len(pose)
    if known is None:
        return stored_obs(scan, np.zeros((n, k)), np.full(n, NO_GOAL))
    q_g, d_g = seeker.q_values(pose)
    return stored_obs(scan, q_g, np.where(known, d_g, NO_GOAL))


def partner_targets(
    batch: Batch, target: DuelingNet, online: DuelingNet, rule: PartnerRule
) -> torch.Tensor:
    """n-step TD targets bootstrapped on the composed action of ``s'`` (module docstring).

    ``online`` picks the action (its Q_o and V_o, as at run time), ``target``
    values it (double DQN); rows with ``goal_d`` = NO_GOAL take the greedy action.
    """
    nxt = batch.next_obs
    assert isinstance(nxt, Mapping)  # stored_obs rows
    scan = torch.as_tensor(nxt[SCAN], dtype=torch.float32)
    q_g = torch.as_tensor(nxt[GOAL_Q], dtype=torch.float32)
    d_g = torch.as_tensor(nxt[GOAL_D], dtype=torch.float32).reshape(-1)
    rewards, discount = torch.from_numpy(batch.rewards), torch.from_numpy(batch.discount)
    done = torch.from_numpy(batch.terminated)
    with torch.no_grad():
        q_o, v_o = online.q_and_v(scan)
        composed = rule.actions(q_g, q_o, v_o, d_g)
        best = torch.where(d_g >= 0, composed, q_o.argmax(dim=1)).unsqueeze(1)
        next_q = target(scan).gather(1, best).squeeze(1)
        return rewards + discount * (1.0 - done) * next_q
