"""Decision time of every policy, and wall time of 1,000 benchmark episodes.

    python benchmarks/policy_speed.py [--calls 2000] [--episodes 1000]

Median wall time of one ``policy.act`` call at batch 1 and batch 64 (random
scans and goals, 1 torch thread), then 1,000 ``cluttered`` episodes of DAAC
at batch 64 through ``daac.eval.runner.run_episodes``. Targets (issue 4):
a DAAC decision at batch 1 <= 0.3 ms; 1,000 episodes <= 60 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from daac.eval.factory import make_policy
from daac.eval.runner import frozen_episodes, run_episodes


def act_ms(policy: object, batch: int, calls: int) -> float:
    rng = np.random.default_rng(0)
    obs = {
        "scan": rng.uniform(0.06, 4.0, (batch, 108)).astype(np.float32),
        "goal": np.column_stack([rng.uniform(0, 5, batch), rng.uniform(-3, 3, batch)]).astype(
            np.float32
        ),
    }
    policy.reset(batch)  # type: ignore[attr-defined]
    for _ in range(50):
        policy.act(obs)  # type: ignore[attr-defined]
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        policy.act(obs)  # type: ignore[attr-defined]
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--episodes", type=int, default=1000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'policy':8s} {'batch 1 (ms)':>13s} {'batch 64 (ms)':>14s}")
    for name in ("daac", "qd", "goal", "avoid", "e2e", "dwa"):
        pol = make_policy(name)
        print(
            f"{name:8s} {act_ms(pol, 1, args.calls):13.3f} {act_ms(pol, 64, args.calls // 4):14.3f}"
        )
    t0 = time.perf_counter()
    sc = frozen_episodes("cluttered", args.episodes, 100_000)
    t_gen = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run_episodes(sc, make_policy("daac"), episodes=args.episodes, seed=100_000, batch=64)
    t_run = time.perf_counter() - t0
    steps = sum(r.steps for r in res)
    print(
        f"{args.episodes} cluttered episodes, DAAC, batch 64: {t_gen + t_run:.1f} s "
        f"({t_gen:.1f} s drawing worlds, {t_run:.1f} s running {steps:,} steps)"
    )


if __name__ == "__main__":
    main()
