"""The fast trainer's learning step: lambda-returns of a rollout, eq. (6)'s loss on them.

:func:`lambda_returns` spreads eq. (7)'s target over a rollout (Peng's Q(lambda), or
Watkins's where :func:`seeker_cut` marks the seeker's steps); :func:`fit_returns` runs
``epochs`` passes of ``minibatches`` updates on the rollout's ``(s_t, a_t, G_t)``.
:mod:`daac.agents.pqn` (the loop: acting, logging, evaluation, resume) calls them; apart
from it so each file stays one subject.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from daac.agents.pqn_config import PQNConfig


def lambda_returns(
    rewards: np.ndarray,
    next_q: np.ndarray,
    terminated: np.ndarray,
    done: np.ndarray,
    gamma: float,
    lam: float,
    cut: np.ndarray | None = None,
) -> np.ndarray:
    """Q(lambda) returns of a (T, N) rollout, computed backwards: Peng's, or Watkins's with ``cut``.

    ``next_q[t]`` is ``max_a Q`` of step t's true successor (the final observation where
    an episode ended); ``terminated`` zeroes it; after a ``done`` step (or the rollout's
    last) the return does not continue into the next step, nor where ``cut[t]`` is set
    (step t+1's action was another policy's: Watkins's cut, ``PQNConfig.seek_trace``).
    """
    T = rewards.shape[0]
    out = np.empty_like(rewards)
    boot = np.where(terminated, 0.0, next_q)
    stop = done if cut is None else done | cut
    g = rewards[T - 1] + gamma * boot[T - 1]
    out[T - 1] = g
    for t in range(T - 2, -1, -1):
        mixed = (1.0 - lam) * boot[t] + lam * g
        g = rewards[t] + gamma * np.where(stop[t], boot[t], mixed)
        out[t] = g
    return out


def seeker_cut(seek: np.ndarray) -> np.ndarray:
    """Watkins's cut of a (T, N) rollout whose step t the seeker drove where ``seek[t]``.

    ``cut[t] = seek[t + 1]``: the return G_t stops (bootstrapping on max Q(s_{t+1}))
    where the *next* action was the seeker's, since the trace past it would follow
    another policy; G_t of a seeker's own step t still learns from r_t. The last row is
    False (G_{T-1} stops at the rollout's end anyway).
    """
    cut = np.zeros(seek.shape, dtype=bool)
    cut[:-1] = seek[1:]
    return cut


def fit_returns(
    model: nn.Module,
    opt: torch.optim.Optimizer,
    rng: np.random.Generator,
    obs: np.ndarray,
    act: np.ndarray,
    g: np.ndarray,
    cfg: PQNConfig,
) -> tuple[float, float, int, int | None]:
    """Eq. (6)'s loss (``cfg.loss``: Huber or squared) of ``Q(s, a)`` against the returns
    ``g``, minimised over ``cfg.epochs`` passes of ``cfg.minibatches`` minibatches (an
    order drawn from ``rng`` per pass), global-norm clipping, bf16 autocast if
    ``cfg.update_dtype`` says so. Returns (mean loss, mean Q of the taken actions, updates,
    the index among them of the first whose loss was not finite, or None).
    """
    x, a, y = torch.from_numpy(obs), torch.from_numpy(act), torch.from_numpy(g)
    size = len(act) // cfg.minibatches
    loss_fn = F.smooth_l1_loss if cfg.loss == "huber" else F.mse_loss
    bf16 = cfg.update_dtype == "bfloat16"
    losses, qs = [], []
    for _ in range(cfg.epochs):
        order = torch.from_numpy(rng.permutation(len(act)))
        for k in range(cfg.minibatches):
            idx = order[k * size : (k + 1) * size]
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                q = model(x[idx]).gather(1, a[idx].unsqueeze(1)).squeeze(1)
                loss = loss_fn(q.float(), y[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.max_grad_norm)
            opt.step()
            losses.append(loss.detach())
            qs.append(q.detach().mean())
    stacked = torch.stack(losses)
    mean = float(stacked.mean())  # one sync per rollout, as before
    bad = None if math.isfinite(mean) else int(torch.nonzero(~torch.isfinite(stacked))[0, 0])
    return mean, float(torch.stack(qs).mean()), len(losses), bad
