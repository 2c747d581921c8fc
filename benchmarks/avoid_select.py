"""The skill-level selection rule of docs/TRAINING.md ("A skill for composed robots on
real maps"), applied to several Avoidance networks.

    python benchmarks/avoid_select.py avoid-seek runs/tw/seed0 runs/tw/seed1 ... \
        [--episodes 300] [--seed 300000] [--json OUT]

Each network (a shipped name, a model folder or a ``daac train`` run folder) drives
alone, greedy, on its 2 m scan (eq. 18's d_l), on the held-out ``training-worlds``
episodes (episode k drawn from ``default_rng([seed, k])``, lidar noise on), exactly as

    daac eval training-worlds --policy avoid --avoid-weights W --d-l 2 --episodes 300 --seed 300000

does. Prints survival (500 steps without touching anything) with its 95% Wilson
interval, mean speed, survival per family (the family of episode k re-drawn from
the same Generator), then the rule's pick: the best survival; networks within one
point of it are separated by mean speed. The first network named is the reference
(the shipped ``avoid-seek``) the pick has to beat; the mean, std and 95% interval
over the others (the seeds) are printed too.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from daac._io import atomic_open
from daac.eval.factory import make_policy, setup_named
from daac.eval.metrics import summarize
from daac.eval.runner import run_episodes
from daac.sim import constants as C
from daac.sim.training_worlds import FAMILIES, TrainingWorldsConfig, training_world
from daac.stats import mean_interval, wilson

TIE = 0.01  # "seeds within one point of the best are separated by mean speed"


def families(episodes: int, seed: int) -> list[str]:
    """The family of each held-out episode: the first draw of its Generator."""
    cfg = TrainingWorldsConfig()
    return [training_world(cfg, np.random.default_rng([seed, k]))[2] for k in range(episodes)]


def measure(ref: str, episodes: int, seed: int, fams: list[str]) -> dict[str, Any]:
    """Survival, its interval, mean speed and survival per family of one network."""
    policy = make_policy("avoid", setup=replace(setup_named("seek"), avoid_weights=ref, d_l=C.D_L))
    res = run_episodes("training-worlds", policy, episodes=episodes, seed=seed)
    s = summarize(res)
    alive = [r.outcome == "success" for r in res]
    per = {}
    for f in FAMILIES:
        got = [a for a, g in zip(alive, fams, strict=True) if g == f]
        per[f] = {"survived": int(sum(got)), "episodes": len(got)}
    return {
        "weights": ref,
        "survival": s["success_rate"],
        "survival_ci": list(wilson(int(sum(alive)), len(alive))),
        "mean_speed": s["mean_speed"],
        "mean_return": s["mean_return"],
        "families": per,
    }


def pick(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The rule: best survival; within TIE of it, the fastest."""
    best = max(r["survival"] for r in rows)
    close = [r for r in rows if r["survival"] >= best - TIE - 1e-12]
    return max(close, key=lambda r: r["mean_speed"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="+", help="reference first (avoid-seek), then the seeds")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=300_000)
    ap.add_argument("--json", type=Path, help="write every figure here")
    args = ap.parse_args()
    fams = families(args.episodes, args.seed)
    rows = []
    print("| network | survival (95% CI) | mean speed (m/s) | " + " | ".join(FAMILIES) + " |")
    print("|---" * (3 + len(FAMILIES)) + "|")
    for ref in args.weights:
        r = measure(ref, args.episodes, args.seed, fams)
        rows.append(r)
        lo, hi = r["survival_ci"]
        cells = [
            f"{v['survived'] / max(v['episodes'], 1):.0%} of {v['episodes']}"
            for v in r["families"].values()
        ]
        print(
            f"| {ref} | {r['survival']:.1%} ({lo:.1%}-{hi:.1%}) | {r['mean_speed']:.3f} | "
            + " | ".join(cells)
            + " |",
            flush=True,
        )
    ref, seeds = rows[0], rows[1:]
    out: dict[str, Any] = {"episodes": args.episodes, "seed": args.seed, "rows": rows}
    if seeds:
        m, s, lo, hi = mean_interval([r["survival"] for r in seeds])
        chosen = pick(seeds)
        beats = chosen["survival"] > ref["survival"]
        out |= {"over_seeds": {"mean": m, "std": s, "ci": [lo, hi]}, "chosen": chosen["weights"]}
        out["beats_reference"] = beats
        print(f"\nover {len(seeds)} seeds: survival {m:.1%} +- {s:.1%} (95% CI {lo:.1%}-{hi:.1%})")
        c = chosen
        print(f"chosen: {c['weights']} ({c['survival']:.1%}, {c['mean_speed']:.3f} m/s)")
        verdict = "beats" if beats else "does NOT beat"
        print(f"it {verdict} the reference {ref['weights']} ({ref['survival']:.1%})")
    if args.json:
        with atomic_open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
