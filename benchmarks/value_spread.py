"""How much an Avoidance network's values say about danger.

    python benchmarks/value_spread.py avoid-spin avoid-spin-pqn [--action-set spin-stop]

Each network (a shipped name or a checkpoint folder) drives 4 cluttered rooms (seeds
1000-1003, 300 steps each; its greedy action, a random one 30% of the time, from one
seeded Generator) on a 2 m scan, and every visited state is binned by the nearest beam
within ~35 deg of the heading. Prints the 5th / 50th / 95th percentiles of max_a Q_o and,
per bin, the means of max_a Q_o, of Q_o(straight) (Table 1's a1) and of the dueling value
stream V (eq. 8's V(s); what eqs. (14)-(16) read as V_o: ``compose.Composer``,
``runtime.Navigator``). Sessions 3 and 9 quoted max_a Q_o under the name V_o; the two
differ (V is the mean of the Q-values, not their max). A network whose values barely
change between the bins gives eq. (16)'s lambda nothing to switch on (docs/TRAINING.md,
the spin-stop skills). The last line per network is session 9's early-fall criterion
(``daac.eval.validation.falls_early``), declared on this script's max_a Q_o: at least 1.0
lower with an obstacle 0.35-0.6 m ahead than with none within 1 m; the same fall of V is
printed beside it, deciding nothing. A network with no state in either bin gets
"undetermined", which the criterion counts as a fail.

``--scans DIR``: instead of driving, each network's V percentiles and median action gap
(max - min of Q_o) on the scans of recorded traces (``daac eval ... --record DIR``),
clipped at 2 m: how two networks value the same states. Ensemble folders work too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import daac.envs  # noqa: F401  (registers the envs)
from daac.agents.pretrained import load_weights_ref
from daac.eval.validation import EARLY_FALL, falls_early
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS

BINS = ((0.0, 0.35), (0.35, 0.6), (0.6, 1.0), (1.0, np.inf))  # metres ahead
AHEAD = slice(40, 68)  # beams within ~+-35 deg of the heading (108 beams over 270 deg)


def on_scans(net: torch.nn.Module, folder: Path, spec: str) -> None:
    """``--scans``: V (eq. 16's V_o) and the action gap max - min of Q_o on recorded scans
    (``daac eval ... --record DIR`` traces), clipped at eq. (18)'s d_l = 2 m."""
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise SystemExit(f"value_spread.py: --scans {folder}: no .npz traces there")
    scans = np.concatenate([np.load(f)["scan"] for f in files])
    x = torch.from_numpy(np.minimum(scans, C.D_L).astype(np.float32))
    with torch.inference_mode():
        q, v = net.q_and_v(x)
    gap = (q.max(dim=1).values - q.min(dim=1).values).numpy()
    pct = np.percentile(v.numpy(), [5, 50, 95])
    print(
        f"{spec}: {len(scans)} recorded scans ({len(files)} traces), V 5th / 50th / 95th"
        f" percentile {' / '.join(f'{p:.2f}' for p in pct)}, median action gap"
        f" {np.median(gap):.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("networks", nargs="+", help="shipped names, checkpoint or ensemble folders")
    ap.add_argument("--action-set", default="spin-stop", choices=sorted(ACTION_SETS))
    ap.add_argument(
        "--scans", type=Path, help="instead: V and action gaps on these recorded traces' scans"
    )
    args = ap.parse_args()
    acts = np.asarray(ACTION_SETS[args.action_set])
    for spec in args.networks:
        net, _ = load_weights_ref(spec, kind="avoid", expect_actions=acts)
        if args.scans is not None:
            on_scans(net, args.scans, spec)
            continue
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
                    qt, vt = net.q_and_v(torch.as_tensor(obs[None], dtype=torch.float32))
                q, v = qt[0].numpy(), float(vt[0])
                rows.append((float(obs[AHEAD].min()), float(q.max()), float(q[0]), v))
                a = int(q.argmax()) if rng.random() > 0.3 else int(rng.integers(len(acts)))
                obs, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    break
        x = np.asarray(rows)
        pct = np.percentile(x[:, 1], [5, 50, 95])
        print(
            f"{spec}: {len(x)} states, max_a Q_o 5th / 50th / 95th percentile "
            + " / ".join(f"{v:.2f}" for v in pct)
        )
        means, values = {}, {}
        for lo, hi in BINS:
            m = (x[:, 0] >= lo) & (x[:, 0] < hi)
            if m.any():
                means[lo], values[lo] = float(x[m, 1].mean()), float(x[m, 3].mean())
                print(
                    f"  obstacle ahead in [{lo:g}, {hi:g}) m, {int(m.sum())} states:"
                    f" max_a Q_o {means[lo]:.2f}, Q_o(straight) {x[m, 2].mean():.2f},"
                    f" V {values[lo]:.2f}"
                )
        if 1.0 in means and 0.35 in means:
            early = falls_early(means[1.0], means[0.35])
            print(
                f"  max_a Q_o falls {means[1.0] - means[0.35]:.2f} from >= 1 m to 0.35-0.6 m:"
                f" early fall {'yes' if early else 'no'} (session 9: >= {EARLY_FALL:g});"
                f" V falls {values[1.0] - values[0.35]:.2f}"
            )
        else:
            print("  early fall undetermined (no state in the >= 1 m or 0.35-0.6 m bin): a fail")
        env.close()


if __name__ == "__main__":
    main()
