"""Ablation of D_g (eq. 15): the goal distance within which DAAC ignores the Avoidance network.

    python benchmarks/ablate_dg.py [--values 0 0.3 0.6 1 1.5 2] [--episodes 100]

Runs DAAC with the shipped weights on validation episodes only: cluttered
rooms from seed 200000 (the benchmark uses 100000), turtlebot3-world pairs
from seed 200001, and 10 noise seeds of three-goals and open-corner. Prints a
markdown table (success / collision rates per suite); the value with the best
mean success over the suites is the default ``D_G_DEFAULT``.
"""

from __future__ import annotations

import argparse

from daac.agents.pretrained import load_weights
from daac.compose import DAAC, Composer, TorchQModel
from daac.eval.metrics import summarize
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import frozen_episodes, run_episodes

SUITES = (
    ("cluttered", 200_000, None),
    ("turtlebot3-world", 200_001, None),
    ("three-goals", 0, 10),
    ("open-corner", 0, 10),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--values", type=float, nargs="+", default=[0.0, 0.3, 0.6, 1.0, 1.5, 2.0])
    ap.add_argument("--episodes", type=int, default=100, help="generated episodes per suite")
    ap.add_argument(
        "--d-l",
        type=float,
        nargs="+",
        default=[2.0, 0.0],
        help="eq. (18) clip distances to cross with D_g (0 = no clipping)",
    )
    args = ap.parse_args()
    goal, _ = load_weights("goal")
    avoid, _ = load_weights("avoid-margin")  # what the composed policies use
    frozen = {
        name: (
            frozen_episodes(name, args.episodes, seed) if reps is None else name,
            seed,
            args.episodes if reps is None else reps,
        )
        for name, seed, reps in SUITES
    }
    print(
        "| d_l (m) | D_g (m) | "
        + " | ".join(f"{n} success / collision" for n, _, _ in SUITES)
        + " | mean success |"
    )
    print("|---" * (len(SUITES) + 3) + "|")
    for d_l, d in [(c, v) for c in args.d_l for v in args.values]:
        rule = DAAC(d_close=d)
        pol = ComposedPolicy(Composer(TorchQModel(goal), TorchQModel(avoid), rule, d_l=d_l or None))
        cells, succ = [], []
        for sc, seed, n in frozen.values():
            s = summarize(run_episodes(sc, pol, episodes=n, seed=seed))
            cells.append(f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}")
            succ.append(s["success_rate"])
        clip = f"{d_l:g}" if d_l else "none"
        print(
            f"| {clip} | {d:g} | " + " | ".join(cells) + f" | {sum(succ) / len(succ):.1%} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
