"""Our fast trainer vs Stable-Baselines3 DQN: wall time to the same evaluation quality.

    python benchmarks/sb3_compare.py [--envs goal avoid] [--seed 0] [--max-steps N]

For each env both sides train until a greedy evaluation on fresh episodes passes the
same bar (``daac.agents.quality``: the same episodes, seeds EVAL_SEED_BASE + k, the
same test), checked every ``eval_every`` env steps:

* goal  (daac/GoalReaching-v0): success >= 99.5% of 256 episodes, path <= 1.2 x straight;
* avoid (daac/ObstacleAvoidance-v0): <= 6% crashes in 128 500-step episodes, >= 0.26 m/s.

(The bars of the presets ours trains with, pqn_goal and pqn_avoid_ln: the issue-3 bars
with a margin.) Reported: training wall time
until the first passing evaluation (evaluation time excluded on both sides), env steps
then, the process CPU time (evaluations included; the fairer figure on a shared machine,
where wall time depends on the other load), and each SB3 grid point's figure.

Fairness: SB3 gets its own settings, not ours. A small grid around SB3's documented DQN
defaults (lr 1e-4, batch 32, train_freq 4, target every 10k steps, 1M replay) and the
RL-Zoo's tuned classic-control settings (lr 4e-3 / 6.3e-4 / 1e-3, batch 64-128,
train_freq 16 with 8 gradient steps, target every 250-600 steps, exploration 0.12-0.16
of the budget, final epsilon 0.04-0.1), on 1 env as SB3 intends (``GRID`` below); its
best point is the one with the least wall time to the bar (declared before the runs).
SB3's MlpPolicy cannot take our 1-D conv trunk, so its avoid net is an MLP (256, 256)
on the 108-beam scan, the RL-Zoo default width; the goal net is (64, 64) like ours.
1 torch thread each, one run at a time.

Progress goes to stderr while a run trains (the result lines on stdout are unchanged): a
line at each evaluation (its figures against the bar) and one every ``--progress`` CPU
seconds between them, each with the run's elapsed CPU s and env steps, so a run of an
hour at 11% of a core can be watched. ``--progress 0`` prints only the evaluations.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import daac.envs  # noqa: F401
from daac.agents.launch import build_config
from daac.agents.pqn import env_config, train_pqn
from daac.agents.pqn_config import PQN_PRESETS, PQNConfig, QualityBar
from daac.agents.quality import EVAL_SEED_BASE, greedy_episodes, passes
from daac.agents.vecenv import make_vector_env

ENVS = {
    "goal": ("daac/GoalReaching-v0", "pqn_goal", [64, 64]),
    "avoid": ("daac/ObstacleAvoidance-v0", "pqn_avoid_ln", [256, 256]),
}

GRID: list[dict[str, Any]] = [
    # SB3's own DQN defaults
    {
        "learning_rate": 1e-4,
        "batch_size": 32,
        "train_freq": 4,
        "gradient_steps": 1,
        "target_update_interval": 10_000,
        "exploration_fraction": 0.1,
        "exploration_final_eps": 0.05,
        "learning_starts": 1000,
    },
    # RL-Zoo CartPole-like: many gradient steps per collection, frequent target copies
    {
        "learning_rate": 2.3e-3,
        "batch_size": 64,
        "train_freq": 256,
        "gradient_steps": 128,
        "target_update_interval": 10,
        "exploration_fraction": 0.16,
        "exploration_final_eps": 0.04,
        "learning_starts": 1000,
    },
    # RL-Zoo MountainCar / LunarLander-like
    {
        "learning_rate": 6.3e-4,
        "batch_size": 128,
        "train_freq": 4,
        "gradient_steps": -1,
        "target_update_interval": 250,
        "exploration_fraction": 0.12,
        "exploration_final_eps": 0.1,
        "learning_starts": 1000,
    },
    {
        "learning_rate": 1e-3,
        "batch_size": 128,
        "train_freq": 16,
        "gradient_steps": 8,
        "target_update_interval": 600,
        "exploration_fraction": 0.1,
        "exploration_final_eps": 0.05,
        "learning_starts": 1000,
    },
]


def _bar_text(bar: QualityBar) -> str:
    """The bar's set thresholds, as the progress lines print them."""
    parts = [
        f"success >= {bar.min_success:.1%}" if bar.min_success is not None else "",
        f"collision <= {bar.max_collision:.1%}" if bar.max_collision is not None else "",
        f"speed >= {bar.min_speed:.3f} m/s" if bar.min_speed is not None else "",
        f"path <= {bar.max_path_ratio:.3f}" if bar.max_path_ratio is not None else "",
    ]
    return ", ".join(p for p in parts if p)


class Progress:
    """Progress lines of one run on stderr: at each evaluation, and every ``every`` CPU
    seconds between them; each with the run's CPU seconds and env steps so far."""

    def __init__(self, label: str, bar: QualityBar, every: float) -> None:
        self.label, self.bar, self.every = label, bar, every
        self.cpu0 = self.last = time.process_time()
        self.quality = "no evaluation yet"
        print(f"[{self.label}] training; bar: {_bar_text(bar)}", file=sys.stderr, flush=True)

    def _line(self, steps: int, text: str) -> None:
        self.last = time.process_time()
        cpu = self.last - self.cpu0
        print(
            f"[{self.label}] {cpu:8.1f} CPU s {steps:>10,d} env steps  {text}",
            file=sys.stderr,
            flush=True,
        )

    def evaluated(self, steps: int, k: int, res: dict[str, float]) -> None:
        """Evaluation ``k`` (from 1) gave ``res`` (``greedy_episodes``'s figures)."""
        verdict = "passes" if passes(self.bar, res) else "below the bar"
        self.quality = (
            f"eval {k}: success {res['success']:.1%} collision {res['collision']:.1%}"
            f" speed {res['speed']:.3f} m/s path {res['path_ratio']:.3f} ({verdict})"
        )
        self._line(steps, self.quality)

    def tick(self, steps: int) -> None:
        """Called often; prints the last evaluation again once ``every`` CPU s have passed."""
        if self.every > 0 and time.process_time() - self.last >= self.every:
            self._line(steps, f"last {self.quality}")


def ours(env: str, seed: int, max_steps: int | None, every: float) -> dict[str, float]:
    """The env's pqn preset, stopped by its own bar."""
    over: dict[str, Any] = {"seed": seed}
    if max_steps:
        over["max_env_steps"] = max_steps
    cfg = build_config(env, ENVS[env][1], over)
    assert isinstance(cfg, PQNConfig)
    per_rollout = cfg.num_envs * cfg.rollout_steps
    progress = Progress(f"{env} daac", cfg.bar, every)
    evals = 0

    def evaluated(steps: int, res: dict[str, float]) -> None:
        nonlocal evals
        evals += 1
        progress.evaluated(steps, evals, res)

    cpu0 = time.process_time()
    with tempfile.TemporaryDirectory() as d:
        r = train_pqn(
            cfg,
            d,
            progress=False,
            callback=lambda rollouts, _: progress.tick(rollouts * per_rollout),
            on_eval=evaluated,
        )
    hit = r["stopped_by"] == "quality"
    return {
        "time_s": r["wall_time"] - r["eval_time"] if hit else math.nan,
        "env_steps": r["env_steps"] if hit else math.nan,
        "wall_s": r["wall_time"],
        "cpu_s": time.process_time() - cpu0,
    }


def sb3(
    env: str,
    seed: int,
    params: dict[str, Any],
    max_steps: int,
    max_seconds: float,
    progress: Progress | None = None,
) -> dict[str, float]:
    """SB3 DQN with ``params`` until the same evaluation passes, or ``max_steps`` env steps
    or ``max_seconds`` of training (evaluations excluded) have passed. ``progress`` is told
    of every evaluation and ticked every 1000 env steps."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    env_id, preset, arch = ENVS[env]
    pq = PQN_PRESETS[preset]
    eval_envs = make_vector_env(env_config(pq, pq.eval_episodes))
    train_env = gym.make(env_id, max_episode_steps=pq.max_episode_steps)

    class Gate(BaseCallback):
        """Every eval_every env steps: the shared greedy evaluation; stop once it passes."""

        def __init__(self) -> None:
            super().__init__()
            self.next, self.k, self.eval_s = pq.eval_every, 0, 0.0
            self.hit: tuple[float, int, float] | None = None
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps % 1000 == 0:
                if progress is not None:
                    progress.tick(self.num_timesteps)
                if time.process_time() - cpu0 > max_seconds:
                    return False  # CPU-time cap (evaluations included)
            if self.num_timesteps < self.next:
                return True
            self.next += pq.eval_every
            t = time.perf_counter()

            def act(obs: np.ndarray) -> np.ndarray:
                return self.model.predict(obs, deterministic=True)[0]

            res = greedy_episodes(eval_envs, act, EVAL_SEED_BASE + self.k, pq.max_episode_steps)
            self.k += 1
            self.eval_s += time.perf_counter() - t
            if progress is not None:
                progress.evaluated(self.num_timesteps, self.k, res)
            if passes(pq.bar, res):
                self.hit = (
                    time.perf_counter() - self.t0 - self.eval_s,
                    self.num_timesteps,
                    time.process_time() - cpu0,
                )
                return False
            return True

    torch.set_num_threads(1)
    model = DQN(
        "MlpPolicy",
        train_env,
        buffer_size=1_000_000,
        gamma=0.99,
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": arch},
        verbose=0,
        **params,
    )
    gate = Gate()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    model.learn(total_timesteps=max_steps, callback=gate)
    wall = time.perf_counter() - t0
    eval_envs.close()
    cpu = time.process_time() - cpu0
    if gate.hit is None:
        return {
            "time_s": math.nan,
            "env_steps": math.nan,
            "wall_s": wall,
            "cpu_s": cpu,
            "steps_run": float(model.num_timesteps),
        }
    return {
        "time_s": gate.hit[0],
        "env_steps": float(gate.hit[1]),
        "wall_s": wall,
        "cpu_s": gate.hit[2],
    }


def _fmt(r: dict[str, float]) -> str:
    if not math.isfinite(r["time_s"]):
        return (
            f"bar not reached: stopped after {r['cpu_s']:.0f} CPU s, {r['wall_s']:.0f} s"
            f" wall, {r.get('steps_run', math.nan):,.0f} env steps"
        )
    return (
        f"{r['time_s']:7.1f} s wall ({r['cpu_s']:.0f} CPU s, evaluations included) to"
        f" the bar at {r['env_steps']:>10,.0f} env steps"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", nargs="+", default=["goal", "avoid"], choices=list(ENVS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=None, help="env-step cap, both sides")
    ap.add_argument("--grid", type=int, nargs="*", help="SB3 grid points to run (default all)")
    ap.add_argument("--max-seconds", type=float, default=600.0, help="CPU-time cap of each SB3 run")
    ap.add_argument("--skip-ours", action="store_true", help="only the SB3 grid")
    ap.add_argument(
        "--progress",
        type=float,
        default=60.0,
        help="CPU seconds between progress lines on stderr (0: only at evaluations)",
    )
    ap.add_argument(
        "--sb3-steps",
        type=int,
        default=None,
        help="SB3's total_timesteps (its exploration_fraction is a share of it; default: the"
        " env-step cap). E.g. 500000 for avoid, fast_avoid's budget, as a user would set it",
    )
    args = ap.parse_args()
    for env in args.envs:
        cap = args.max_steps or PQN_PRESETS[ENVS[env][1]].max_env_steps
        mine = {"time_s": math.nan, "env_steps": math.nan, "wall_s": 0.0}
        if not args.skip_ours:
            mine = ours(env, args.seed, args.max_steps, args.progress)
            print(f"{env:5s} daac pqn preset        {_fmt(mine)}", flush=True)
        best: dict[str, float] | None = None
        for i, params in enumerate(GRID):
            if args.grid is not None and i not in args.grid:
                continue
            bar = PQN_PRESETS[ENVS[env][1]].bar
            watch = Progress(f"{env} sb3 grid {i}", bar, args.progress)
            r = sb3(env, args.seed, params, args.sb3_steps or cap, args.max_seconds, watch)
            print(f"{env:5s} sb3 grid point {i}        {_fmt(r)}", flush=True)
            if math.isfinite(r["time_s"]) and (best is None or r["time_s"] < best["time_s"]):
                best = r
        if best is not None and math.isfinite(mine["time_s"]):
            print(f"{env:5s} speed-up over SB3's best: {best['time_s'] / mine['time_s']:.1f}x")


if __name__ == "__main__":
    main()
