"""Updates per second of the PQN Avoidance update: fp32, bf16 autocast, torch.compile.

    python benchmarks/pqn_update_speed.py [--preset pqn_avoid_ln] [--repeats 5] [--updates 40]

The update is the inner step of ``daac.agents.pqn_update.fit_returns``, on the preset's
network and minibatch (pqn_avoid_ln: the Fig. 2 trunk with LayerNorms, 128-wide streams,
512 samples): forward, gather, Huber loss, backward, global-norm clipping, fused Adam.
Inputs are scans drawn from the preset's own envs (random actions), targets random returns
of the same scale.
Variants: ``fp32`` (what the trainer runs), ``bf16`` (forward and loss under
``torch.autocast("cpu", torch.bfloat16)``; weights, gradients and Adam stay fp32),
``compile`` (``torch.compile`` of the network, fp32) and ``compile+bf16``. Each variant is
warmed up first (its compile time is printed), then timed ``--repeats`` times over
``--updates`` updates, interleaved so that load changes hit every variant alike; the
median updates per wall second is reported with the spread, and the median updates per
CPU second of the process (1 torch thread, so this is the figure a shared machine's load
does not move). Also printed: how far the
bf16 loss and gradients are from fp32's on one batch (learning itself is not tested).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from daac.agents.launch import build_config
from daac.agents.networks import build_network, network_spec_for
from daac.agents.pqn import env_config
from daac.agents.vecenv import make_vector_env, obs_shape


def batch(cfg: Any, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``n`` observations from the preset's envs under random actions, actions, targets."""
    envs = make_vector_env(env_config(cfg, 64))
    k = int(envs.single_action_space.n)
    rng = np.random.default_rng(seed)
    obs, _ = envs.reset(seed=seed)
    rows = []
    while sum(len(o) for o in rows) < n:
        obs, *_ = envs.step(rng.integers(0, k, size=64))
        rows.append(np.asarray(obs, dtype=np.float32))
    envs.close()
    x = torch.from_numpy(np.concatenate(rows)[:n])
    a = torch.from_numpy(rng.integers(0, k, size=n))
    y = torch.from_numpy(rng.normal(5.0, 5.0, size=n).astype(np.float32))
    return x, a, y


def make_step(
    cfg: Any, k: int, shape: Any, bf16: bool, compiled: bool, seed: int
) -> tuple[Callable[[torch.Tensor, torch.Tensor, torch.Tensor], float], torch.nn.Module]:
    torch.manual_seed(seed)
    model = build_network(network_spec_for(cfg.network, shape, k))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate, fused=True)
    net: Any = torch.compile(model) if compiled else model
    loss_fn = F.smooth_l1_loss if cfg.loss == "huber" else F.mse_loss

    def step(x: torch.Tensor, a: torch.Tensor, y: torch.Tensor) -> float:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            q = net(x).gather(1, a.unsqueeze(1)).squeeze(1)
            loss = loss_fn(q.float(), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.max_grad_norm)
        opt.step()
        return float(loss.detach())

    return step, model


def grad_gap(
    cfg: Any, k: int, shape: Any, x: torch.Tensor, a: torch.Tensor, y: torch.Tensor
) -> str:
    """Relative difference of the bf16 loss and gradient from fp32's on the same weights."""
    torch.manual_seed(0)
    model = build_network(network_spec_for(cfg.network, shape, k))
    out = []
    for bf16 in (False, True):
        model.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            q = model(x).gather(1, a.unsqueeze(1)).squeeze(1)
            loss = F.smooth_l1_loss(q.float(), y)
        loss.backward()
        g = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])
        out.append((float(loss.detach()), g))
    (l32, g32), (l16, g16) = out
    rel = float((g16 - g32).norm() / g32.norm())
    cos = float(F.cosine_similarity(g16, g32, dim=0))
    return (
        f"bf16 vs fp32 on one batch: loss {l16:.4f} vs {l32:.4f},"
        f" gradient rel. error {rel:.3f}, cosine {cos:.4f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="pqn_avoid_ln")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--updates", type=int, default=40)
    ap.add_argument("--variants", nargs="+", default=["fp32", "bf16", "compile", "compile+bf16"])
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = build_config("avoid", args.preset, {})
    size = cfg.num_envs * cfg.rollout_steps // cfg.minibatches
    envs = make_vector_env(env_config(cfg, 1))
    shape, k = obs_shape(envs.single_observation_space), int(envs.single_action_space.n)
    envs.close()
    x, a, y = batch(cfg, size, seed=0)
    n_par = sum(
        p.numel() for p in build_network(network_spec_for(cfg.network, shape, k)).parameters()
    )
    print(f"{args.preset}: minibatch {size}, {n_par:,} parameters")
    print(grad_gap(cfg, k, shape, x, a, y))
    steps = {}
    for v in args.variants:
        t = time.perf_counter()
        step, _ = make_step(cfg, k, shape, bf16="bf16" in v, compiled="compile" in v, seed=0)
        for _ in range(5):
            step(x, a, y)
        print(
            f"{v}: warm-up (5 updates, compilation included) {time.perf_counter() - t:.1f} s",
            flush=True,
        )
        steps[v] = step
    rates: dict[str, list[float]] = {v: [] for v in args.variants}
    cpu_rates: dict[str, list[float]] = {v: [] for v in args.variants}
    for _ in range(args.repeats):
        for v, step in steps.items():
            t, c = time.perf_counter(), time.process_time()
            for _ in range(args.updates):
                step(x, a, y)
            rates[v].append(args.updates / (time.perf_counter() - t))
            cpu_rates[v].append(args.updates / (time.process_time() - c))
    first = args.variants[0]
    base, cpu_base = statistics.median(rates[first]), statistics.median(cpu_rates[first])
    print("updates per wall second, then per CPU second (1 thread: the load-free figure)")
    for v, r in rates.items():
        med, cpu = statistics.median(r), statistics.median(cpu_rates[v])
        spread = f"min {min(r):.1f}, max {max(r):.1f}"
        print(
            f"{v:14s} {med:7.1f} updates/s ({spread}; {med / base:.2f}x {first})"
            f" | {cpu:7.1f} per CPU s ({cpu / cpu_base:.2f}x)"
        )


if __name__ == "__main__":
    main()
