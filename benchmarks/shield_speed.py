"""Decision time with the safety shield, at batch 1 and 64 (a benchmark, not a test).

    python benchmarks/shield_speed.py [--calls 2000] [--repeats 5]

Scans and goals are the ones DAAC met on 20 validation ``cluttered`` rooms
(seed 200000, recorded), so the shield sees real clutter (and its fallback
as often as DAAC needs it), plus a worst case: random scans of returns
0.06-4 m on every beam. Prints the median time of one ``act`` call (DAAC
alone, DAAC + shield) and of ``Shield.decide`` alone, the median of
``--repeats`` runs of ``--calls`` calls each. Target (issue 9): a decision
with the shield <= 0.3 ms at batch 1.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from daac.eval.factory import make_policy
from daac.eval.runner import frozen_episodes, run_episodes
from daac.safety import Shield
from daac.sim.config import LidarConfig, RobotConfig


def median_ms(fn: Callable[[int], object], n: int, calls: int, repeats: int) -> float:
    for j in range(50):  # warm-up (numba, torch)
        fn(j % n)
    runs = []
    for _ in range(repeats):
        t = []
        for j in range(calls):
            t0 = time.perf_counter()
            fn(j % n)
            t.append(time.perf_counter() - t0)
        runs.append(statistics.median(t))
    return statistics.median(runs) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)  # as the runner does: small nets, shared cores
    res = run_episodes(
        frozen_episodes("cluttered", 20, 200_000), make_policy("daac"), seed=200_000, record=True
    )
    scans = np.concatenate([r.trace.scan[:-1] for r in res if r.trace]).astype(np.float32)
    goals = np.concatenate([r.trace.goal[:-1] for r in res if r.trace]).astype(np.float32)
    rng = np.random.default_rng(0)
    worst = rng.uniform(0.06, 4.0, scans.shape).astype(np.float32)
    shield = Shield(RobotConfig(), LidarConfig())
    daac, shielded = make_policy("daac"), make_policy("daac", shield=True)
    print(f"{len(scans)} recorded decisions; margin {shield.config.margin:g} m,"
          f" horizon {shield.config.horizon:.3f} s")  # fmt: skip
    for name, sc in (("recorded cluttered scans", scans), ("random scans (worst case)", worst)):
        fb = shield.decide(sc.astype(np.float64), np.zeros(len(sc), dtype=np.int64)).fallback
        print(f"\n{name}: no action allowed on {fb.mean():.1%} of them")
        for batch in (1, 64):
            n = len(sc) // batch
            obs = [
                {
                    "scan": sc[j * batch : (j + 1) * batch],
                    "goal": goals[j * batch : (j + 1) * batch],
                }
                for j in range(n)
            ]
            prop = np.zeros(batch, dtype=np.int64)
            for pol in (daac, shielded):
                pol.reset(batch)

            def run_daac(j: int, obs: list = obs) -> object:
                return daac.act(obs[j])

            def run_shielded(j: int, obs: list = obs) -> object:
                return shielded.act(obs[j])

            def run_core(j: int, obs: list = obs, prop: np.ndarray = prop) -> object:
                return shield.decide(obs[j]["scan"], prop)

            t_daac = median_ms(run_daac, n, args.calls, args.repeats)
            t_sh = median_ms(run_shielded, n, args.calls, args.repeats)
            t_core = median_ms(run_core, n, args.calls, args.repeats)
            print(f"  batch {batch:2d}: daac {t_daac:.3f} ms, daac+shield {t_sh:.3f} ms,"
                  f" Shield.decide alone {t_core:.3f} ms per call")  # fmt: skip


if __name__ == "__main__":
    main()
