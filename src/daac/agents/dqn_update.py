"""The DQN trainer's learning step: Adam, eq. (7)'s targets, eq. (6)'s loss, the target refresh.

:func:`td_targets` is eq. (7) with n-step returns (Double DQN optional); :func:`td_step`
is one gradient step of eq. (6) on a replayed minibatch against them, or against
:func:`daac.agents.partner.partner_targets` with ``seek_target: composed``;
:func:`sync_target` refreshes the target network. :mod:`daac.agents.dqn` (the loop:
acting, replay, logging) calls them; apart from it so each file stays one subject.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import torch
import torch.nn.functional as F

from daac.agents.config import DQNConfig
from daac.agents.networks import DuelingNet
from daac.agents.partner import SCAN, PartnerRule, partner_targets
from daac.agents.replay import Batch
from daac.agents.vecenv import to_torch

LossFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def make_optimizer(config: DQNConfig, params: Iterable[torch.nn.Parameter]) -> torch.optim.Adam:
    """Adam at ``config.learning_rate`` with the kernel ``config.optimizer_impl`` names."""
    impl = config.optimizer_impl
    opt_kw: dict[str, Any] = {"fused": True} if impl == "fused" else {"foreach": impl == "foreach"}
    return torch.optim.Adam(params, lr=config.learning_rate, **opt_kw)


def loss_fn(config: DQNConfig) -> LossFn:
    """Eq. (6)'s loss: squared error as written, or Huber (``config.loss``)."""
    return F.smooth_l1_loss if config.loss == "huber" else F.mse_loss


def td_targets(
    batch: Batch, target: torch.nn.Module, online: torch.nn.Module | None = None
) -> torch.Tensor:
    """TD targets of eq. (7) with n-step returns: ``R + discount * (1 - d) * Q_target(s', a*)``.

    ``batch.rewards`` holds ``R = sum_{k<m} gamma^k r_{t+k}`` and
    ``batch.discount`` ``gamma^m`` (m = 1 for eq. 7 as written). ``a*`` is
    ``argmax_a Q_target(s', a)``, or ``argmax_a Q_online(s', a)`` when
    ``online`` is given (Double DQN).
    """
    next_obs = to_torch(batch.next_obs)
    rewards, discount = torch.from_numpy(batch.rewards), torch.from_numpy(batch.discount)
    done = torch.from_numpy(batch.terminated)
    with torch.no_grad():
        if online is None:
            next_q = target(next_obs).max(dim=1).values
        else:
            best = online(next_obs).argmax(dim=1, keepdim=True)
            next_q = target(next_obs).gather(1, best).squeeze(1)
        return rewards + discount * (1.0 - done) * next_q


def td_step(
    batch: Batch,
    model: DuelingNet,
    target: DuelingNet,
    optimizer: torch.optim.Optimizer,
    loss: LossFn,
    config: DQNConfig,
    partner: PartnerRule | None,
) -> tuple[float, float]:
    """One gradient step on eq. (6) against the n-step target of eq. (7).

    Composed targets (``partner`` given) read the scan of ``batch.obs``. Returns
    (loss, mean Q of the batch).
    """
    obs = batch.obs
    if partner is not None:
        assert isinstance(obs, Mapping)
        obs = obs[SCAN]
        picker = model if config.double_dqn else target
        y = partner_targets(batch, target, picker, partner)
    else:
        y = td_targets(batch, target, model if config.double_dqn else None)
    actions = torch.from_numpy(batch.actions).unsqueeze(1)
    q = model(to_torch(obs)).gather(1, actions).squeeze(1)  # Q(s, a)
    value = loss(q, y)  # eq. (6)
    optimizer.zero_grad(set_to_none=True)
    value.backward()
    if config.max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.max_grad_norm)
    optimizer.step()
    return float(value.item()), float(q.detach().mean().item())


def sync_target(target: torch.nn.Module, model: torch.nn.Module, tau: float) -> None:
    """theta_target <- tau * theta + (1 - tau) * theta_target (a copy when tau = 1)."""
    if tau >= 1.0:
        target.load_state_dict(model.state_dict())
        return
    with torch.no_grad():
        for t, s in zip(target.parameters(), model.parameters(), strict=True):
            t.lerp_(s, tau)
