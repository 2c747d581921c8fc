"""Choose the shield's margin and horizon on validation episodes only (docs/shield.md).

    python benchmarks/shield_validate.py [--policy daac] [--margins 0.02 0.05] \
        [--horizons 1.5 3.0 5.236] [--episodes 100] [--out shield-validation.json]

Runs POLICY + shield for every (margin, horizon) on the validation suites of
benchmarks/ablate_compose.py -- ``cluttered`` and ``cluttered-dense`` rooms
from seed 200000 and ``turtlebot3-world`` pairs from seed 200001 (the
benchmark uses 100000 and 0) -- prints one markdown row per pair and applies
the rule declared in docs/shield.md before the runs:

1. keep the pairs whose collision rate is <= 0.5% on every validation suite;
   if none, keep those with the fewest collisions over the suites;
2. among them, the highest total success;
3. ties: the smaller margin, then the shorter horizon.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from daac.eval.factory import make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import frozen_episodes, run_episodes
from daac.safety import ShieldConfig

SUITES = (
    ("cluttered", 200_000, None),
    ("cluttered-dense", 200_000, None),
    ("turtlebot3-world", 200_001, 50),
)
COLLISION_TARGET = 0.005  # issue 9: DAAC + shield collisions <= 0.5% on every suite


def choose(rows: list[dict]) -> dict:
    """The rule of the module docstring, applied to rows of {margin, horizon, suites}."""

    def coll(r: dict) -> list[float]:
        return [s["collision_rate"] for s in r["suites"].values()]

    keep = [r for r in rows if max(coll(r)) <= COLLISION_TARGET]
    if not keep:
        fewest = min(sum(s["collisions"] for s in r["suites"].values()) for r in rows)
        keep = [r for r in rows if sum(s["collisions"] for s in r["suites"].values()) == fewest]
    return max(
        keep,
        key=lambda r: (
            sum(s["successes"] for s in r["suites"].values()),
            -r["margin"],
            -r["horizon"],
        ),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="daac")
    ap.add_argument("--margins", type=float, nargs="+", default=[0.02, 0.05])
    quarter = math.pi / 2 / 0.3  # a quarter circle of Table 1's sharpest turn (0.3 rad/s)
    ap.add_argument("--horizons", type=float, nargs="+", default=[1.5, 3.0, quarter])
    ap.add_argument("--episodes", type=int, default=100, help="generated rooms per suite")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--out", default="shield-validation.json")
    args = ap.parse_args()
    suites = [
        (name, frozen_episodes(name, reps or args.episodes, seed), seed)
        for name, seed, reps in SUITES
    ]
    rows = []
    print("| margin m | horizon s | " + " | ".join(f"{n} succ / coll" for n, _, _ in SUITES) + " |")
    print("|---|---|" + "---|" * len(SUITES))
    for margin in args.margins:
        for horizon in args.horizons:
            cfg = ShieldConfig(margin=margin, horizon=horizon)
            policy = make_policy(args.policy, shield=cfg)
            row = {"margin": margin, "horizon": horizon, "suites": {}}
            for name, sc, seed in suites:
                res = run_episodes(sc, policy, seed=seed, batch=args.batch)
                s = summarize(res)
                row["suites"][name] = {
                    "episodes": len(res),
                    "success_rate": s["success_rate"],
                    "collision_rate": s["collision_rate"],
                    "successes": sum(r.success for r in res),
                    "collisions": sum(r.outcome == "collision" for r in res),
                    "override_rate": s["override_rate"],
                }
            rows.append(row)
            cells = " | ".join(
                f"{v['success_rate']:.1%} / {v['collision_rate']:.1%}"
                for v in row["suites"].values()
            )
            print(f"| {margin:g} | {horizon:.2f} | {cells} |", flush=True)
    best = choose(rows)
    print(f"\nchosen by the rule: margin {best['margin']:g} m, horizon {best['horizon']:.3f} s")
    Path(args.out).write_text(json.dumps({"rows": rows, "chosen": best}, indent=2) + "\n")


if __name__ == "__main__":
    main()
