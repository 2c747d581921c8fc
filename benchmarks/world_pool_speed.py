"""Procedural worlds: env-steps/s of a batched ObstacleAvoidance env with and without drawing
worlds ahead (``world_pool``), and the time one world takes to draw.

    python benchmarks/world_pool_speed.py [--pools 0 64] [--envs 64] [--seconds 4] [--repeats 3]

Random actions, so episodes are short (tens of steps) and resets frequent: the case where
drawing a ``cluttered`` world (a room, its clutter and a reachability search) costs more
than the steps. Wall and process CPU rates are both printed: the pool's thread moves the
drawing off the stepping thread (it helps the wall rate when a core is free), it does not
make a world cheaper.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import daac.envs  # noqa: F401  (registers the ids)
from daac.envs import AVOID_ENV_ID
from daac.sim.builtin import load_scenario


def draw_ms(name: str, n: int = 60) -> float:
    """Median milliseconds to draw one episode of scenario ``name``."""
    sc = load_scenario(name)
    sc.episode(0, np.random.default_rng(0))  # compile
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        sc.episode(k, np.random.default_rng([1, k]))
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def rates(name: str, pool: int, envs: int, seconds: float) -> tuple[float, float, float]:
    """(env-steps per wall second, per CPU second of this process, episodes ended per s)."""
    kw = {"world_pool": pool} if pool else {}
    env = gym.make_vec(
        AVOID_ENV_ID, num_envs=envs, vectorization_mode="vector_entry_point", scenario=name, **kw
    )
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 5, size=(4096, envs))
    for k in range(100):
        env.step(acts[k])
    t0, c0, k, ends = time.perf_counter(), time.process_time(), 0, 0
    while time.perf_counter() - t0 < seconds:
        _, _, te, tr, _ = env.step(acts[k % 4096])
        ends += int(np.sum(te | tr))
        k += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return k * envs / wall, k * envs / cpu, ends / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["cluttered", "cluttered-dense"])
    ap.add_argument("--pools", nargs="+", type=int, default=[0, 64])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    for name in args.scenarios:
        print(f"{name}: one world drawn in {draw_ms(name):.2f} ms (median)")
        for pool in args.pools:
            runs = [rates(name, pool, args.envs, args.seconds) for _ in range(args.repeats)]
            wall, cpu, ends = (statistics.median(x) for x in zip(*runs, strict=True))
            print(
                f"  world_pool {pool:3d}, {args.envs} envs: {wall:9,.0f} env-steps/s wall, "
                f"{cpu:9,.0f} per CPU-s, {ends:6,.0f} resets/s",
                flush=True,
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
