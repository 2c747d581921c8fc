"""Our DQN trainer vs Stable-Baselines3's DQN on daac/GoalReaching-v0: wall time to a return.

    python benchmarks/sb3_compare.py [--target 15] [--steps 150000]

Both get the same network size (2 -> 64 -> 64 -> 5; SB3 has no dueling head),
the same learning rate, batch, update ratio, target period and epsilon
schedule (fast_goal), and 1 torch thread. Reported: wall time (s) until the
mean return of the last 100 episodes first reaches --target, env steps then,
and updates/s. SB3 steps a single env (its DQN is single-env by design).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

from daac.agents.config import PRESETS
from daac.agents.dqn import read_episodes_csv, train
from daac.envs import GOAL_ENV_ID


def first_hit(
    times: np.ndarray, returns: np.ndarray, steps: np.ndarray, target: float
) -> tuple[float, float]:
    """(wall time, env steps) when the mean of the last 100 returns first reaches target."""
    if len(returns) < 100:
        return float("nan"), float("nan")
    roll = np.convolve(returns, np.ones(100) / 100, mode="valid")
    hit = np.flatnonzero(roll >= target)
    if len(hit) == 0:
        return float("nan"), float("nan")
    k = hit[0] + 99
    return float(times[k]), float(steps[k])


def ours(target: float, steps: int) -> dict[str, float]:
    # fast_goal as shipped (1500 episodes, ~140k env steps; epsilon decays over the first
    # 375 episodes), capped at the same env-step budget as SB3
    cfg = dataclasses.replace(PRESETS["fast_goal"], max_env_steps=steps)
    with tempfile.TemporaryDirectory() as d:
        r = train(cfg, d, progress=False)
        log = read_episodes_csv(d)
    t, n = first_hit(log["wall_time"], log["return"], log["env_steps"], target)
    return {"time_s": t, "env_steps": n, "updates_per_s": r.updates_per_s}


def sb3(target: float, steps: int) -> dict[str, float]:
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    fast = PRESETS["fast_goal"]
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(GOAL_ENV_ID))

    class Log(BaseCallback):
        """Wall time, return and env steps of every finished episode."""

        def __init__(self) -> None:
            super().__init__()
            self.t0 = time.perf_counter()
            self.rows: list[tuple[float, float, int]] = []

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self.rows.append(
                        (time.perf_counter() - self.t0, info["episode"]["r"], self.num_timesteps)
                    )
            return True

    torch.set_num_threads(1)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=fast.learning_rate,
        buffer_size=fast.buffer_size,
        learning_starts=fast.learning_starts,
        batch_size=fast.batch_size,
        train_freq=fast.train_freq,
        gradient_steps=1,
        gamma=fast.gamma,
        target_update_interval=fast.target_update_period * fast.train_freq,
        exploration_fraction=0.25,
        exploration_final_eps=fast.epsilon_end,
        max_grad_norm=fast.max_grad_norm,
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        device="cpu",
        stats_window_size=100,
    )
    cb = Log()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=cb)
    wall = time.perf_counter() - t0
    updates = max(0, (steps - fast.learning_starts) // fast.train_freq)
    rows = np.asarray(cb.rows, dtype=np.float64).reshape(-1, 3)
    t, n = first_hit(rows[:, 0], rows[:, 1], rows[:, 2], target)
    return {"time_s": t, "env_steps": n, "updates_per_s": updates / wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", type=float, default=15.0, help="mean return of 100 episodes")
    ap.add_argument("--steps", type=int, default=150_000, help="env-step budget")
    args = ap.parse_args()
    for name, fn in (("daac trainer (16 envs)", ours), ("stable-baselines3 DQN", sb3)):
        r = fn(args.target, args.steps)
        print(
            f"{name:24s} time to return {args.target:g}: {r['time_s']:7.1f} s "
            f"at {r['env_steps']:>8,.0f} env steps; {r['updates_per_s']:6.0f} updates/s"
        )


if __name__ == "__main__":
    main()
