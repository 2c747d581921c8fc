"""How much an Avoidance network's values say about danger (what eq. (16) reads as V_o).

    python benchmarks/value_spread.py avoid-spin avoid-spin-pqn [--action-set spin-stop]

Each network (a shipped name or a checkpoint folder) drives 4 cluttered rooms (seeds
1000-1003, 300 steps each; its greedy action, a random one 30% of the time, from one
seeded Generator) on a 2 m scan, and every visited state is binned by the nearest beam
within ~35 deg of the heading. Prints V_o's 5th / 50th / 95th percentiles and, per
bin, the mean of V_o = max_a Q_o and of Q_o(straight) (Table 1's a1). A network whose
values barely change between the bins gives eq. (16)'s lambda nothing to switch on
(docs/TRAINING.md, the spin-stop skills). The last line per network is session 9's
early-fall criterion (``daac.eval.validation.falls_early``): V_o at least 1.0 lower with an
obstacle 0.35-0.6 m ahead than with none within 1 m.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

import daac.envs  # noqa: F401  (registers the envs)
from daac.agents.checkpoint import load_checkpoint
from daac.agents.pretrained import SHIPPED, load_weights
from daac.eval.validation import EARLY_FALL, falls_early
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS

BINS = ((0.0, 0.35), (0.35, 0.6), (0.6, 1.0), (1.0, np.inf))  # metres ahead
AHEAD = slice(40, 68)  # beams within ~+-35 deg of the heading (108 beams over 270 deg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("networks", nargs="+", help="shipped names or checkpoint folders")
    ap.add_argument("--action-set", default="spin-stop", choices=sorted(ACTION_SETS))
    args = ap.parse_args()
    acts = np.asarray(ACTION_SETS[args.action_set])
    for spec in args.networks:
        if spec in SHIPPED:
            net, _ = load_weights(spec, expect_actions=acts)
        else:
            net, _ = load_checkpoint(spec, expect_kind="avoid", expect_actions=acts)
        env = gym.make(
            "daac/ObstacleAvoidance-v0",
            scenario="cluttered",
            action_set=args.action_set,
            lidar_range=C.D_L,
        )
        rng = np.random.default_rng(0)
        rows = []
        for ep in range(4):
            obs, _ = env.reset(seed=1000 + ep)
            for _ in range(300):
                with torch.inference_mode():
                    q = net(torch.as_tensor(obs[None], dtype=torch.float32))[0].numpy()
                rows.append((float(obs[AHEAD].min()), float(q.max()), float(q[0])))
                a = int(q.argmax()) if rng.random() > 0.3 else int(rng.integers(len(acts)))
                obs, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    break
        x = np.asarray(rows)
        pct = np.percentile(x[:, 1], [5, 50, 95])
        print(
            f"{spec}: {len(x)} states, V_o 5th / 50th / 95th percentile "
            + " / ".join(f"{v:.2f}" for v in pct)
        )
        means = {}
        for lo, hi in BINS:
            m = (x[:, 0] >= lo) & (x[:, 0] < hi)
            if m.any():
                means[lo] = float(x[m, 1].mean())
                print(
                    f"  obstacle ahead in [{lo:g}, {hi:g}) m, {int(m.sum())} states:"
                    f" V_o {means[lo]:.2f}, Q_o(straight) {x[m, 2].mean():.2f}"
                )
        if 1.0 in means and 0.35 in means:
            early = falls_early(means[1.0], means[0.35])
            print(
                f"  V_o falls {means[1.0] - means[0.35]:.2f} from >= 1 m to 0.35-0.6 m:"
                f" early fall {'yes' if early else 'no'} (session 9: >= {EARLY_FALL:g})"
            )
        env.close()


if __name__ == "__main__":
    main()
