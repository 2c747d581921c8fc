"""Simulator speed: env-steps/s of the native vector envs and the single-env step time.

    python benchmarks/sim_speed.py [--repeats 5] [--seconds 1.0] [--json out.json]

Random actions (so episodes end and autoreset is part of the cost), lidar
noise on, medians over ``--repeats`` timed windows after a warm-up that also
compiles every kernel. Targets (issue 2): >= 200k steps/s with ~20 obstacle
edges, >= 50k with ~100, ROS-map worlds >= 50k, single step <= 20 us.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import gymnasium as gym
import numba
import numpy as np

from daac.envs import AVOID_ENV_ID, ENV_IDS
from daac.sim.builtin import AvoidTraining
from daac.sim.procedural import RoomConfig


def vector_rate(
    env_id: str,
    num_envs: int,
    scenario: object,
    seconds: float,
    repeats: int,
    parallel: bool = False,
) -> float:
    """Median env-steps/s of the registered vector env over ``repeats`` windows."""
    env = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        scenario=scenario,
        parallel=parallel,
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 5, size=(4096, num_envs))
    t_end = time.perf_counter() + max(1.0, seconds)
    k = 0
    while time.perf_counter() < t_end:  # warm-up: compiles serial/parallel paths and resets
        env.step(acts[k % 4096])
        k += 1
    rates = []
    for _ in range(repeats):
        n = 0
        t0 = time.perf_counter()
        while (dt := time.perf_counter() - t0) < seconds:
            for _ in range(20):
                env.step(acts[k % 4096])
                k += 1
            n += 20
        rates.append(n * num_envs / dt)
    env.close()
    return statistics.median(rates)


def single_step_us(env_id: str, steps: int, repeats: int) -> float:
    """Median wall time of one ``gymnasium.make(env_id).step`` call, microseconds."""
    env = gym.make(env_id)
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 5, size=steps)
    meds = []
    for _ in range(repeats + 1):
        times = np.empty(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            _, _, term, trunc, _ = env.step(int(acts[k]))
            times[k] = time.perf_counter() - t0
            if term or trunc:
                env.reset()
        meds.append(float(np.median(times)) * 1e6)
    return statistics.median(meds[1:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--envs", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()

    room20 = AvoidTraining()  # 4 walls + 4 boxes = 20 edges, plus 6 discs
    room100 = AvoidTraining(room=RoomConfig(num_boxes=24, num_circles=0))  # 4 + 96 edges
    cases = [
        ("avoid-training, 20 edges + 6 discs", AVOID_ENV_ID, room20, 200_000),
        ("avoid-training, 100 edges", AVOID_ENV_ID, room100, 50_000),
        ("turtlebot3-world (ROS map)", AVOID_ENV_ID, "turtlebot3-world", 50_000),
    ]
    print(
        f"numba {numba.__version__}, threading layer: {numba.config.THREADING_LAYER}, "
        f"threads {numba.get_num_threads()}, {platform.processor() or platform.machine()}"
    )
    results: dict[str, object] = {}
    print(f"{'case':38s} {'N':>5s} {'kernel':>8s} {'env-steps/s':>12s} {'target':>10s}")
    for name, env_id, scen, target in cases:
        for n in args.envs:
            for parallel in (False, True):
                rate = vector_rate(env_id, n, scen, args.seconds, args.repeats, parallel)
                ok = "ok" if rate >= target else "BELOW"
                kind = "threads" if parallel else "serial"
                print(f"{name:38s} {n:5d} {kind:>8s} {rate:12,.0f} {target:10,d} {ok}")
                results[f"{name} N={n} {kind}"] = rate
    for env_id in ENV_IDS:
        us = single_step_us(env_id, 5000, args.repeats)
        ok = "ok" if us <= 20 else "ABOVE"
        print(f"single {env_id:31s} {'1':>5s} {us:10.1f} us {'<= 20 us':>10s} {ok}")
        results[f"single {env_id} us"] = us
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
