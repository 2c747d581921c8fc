"""Choose the planner's constants on validation episodes (never the benchmark's).

python benchmarks/ablate_planner.py [--lookahead 1.2 1.5 2 3] [--inflation 0.05 0.15]
python benchmarks/ablate_planner.py --shield --lookahead 2 --replan-distance 0.5 1.0
python benchmarks/ablate_planner.py --shield --kinematic --waypoint-distance path carrot
python benchmarks/ablate_planner.py --shield --mark-scan   # the obstacle layer on

DAAC (default setup) behind the A* planner on 50 turtlebot3-world pairs of
seed 200001 and 50 bookstore pairs of seed 200004 (the bench uses seed 0).
Rule, fixed before the runs (docs/design.md): the highest mean success over
the two suites; within 2 points, the lower mean collision rate. Session 3's
rules behind the shield are in docs/RESULTS.md ("Map worlds and the global
planner").
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from typing import Any

from daac.eval.factory import make_policy
from daac.eval.metrics import summarize
from daac.eval.planned import PlannedPolicy
from daac.eval.runner import frozen_episodes, run_episodes
from daac.planning import PlannerConfig
from daac.safety.policy import ShieldedPolicy

VALIDATION = (("turtlebot3-world", 200001, 50), ("bookstore", 200004, 50))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lookahead", type=float, nargs="+", default=[1.2, 1.5, 2.0, 3.0])
    ap.add_argument("--inflation", type=float, nargs="+", default=[0.05, 0.15])
    ap.add_argument("--replan-distance", type=float, nargs="+", default=[0.5])
    ap.add_argument("--waypoint-distance", nargs="+", default=["path"])
    ap.add_argument("--kinematic", action="store_true", help="the kinematic planner")
    ap.add_argument("--mark-scan", action="store_true", help="mark scans in the costmap")
    ap.add_argument("--shield", action="store_true", help="DAAC+planner behind the shield")
    ap.add_argument("--setup", default="seek")
    args = ap.parse_args()
    inner = make_policy("daac", setup=args.setup)
    suites = [(name, frozen_episodes(name, n, seed), seed, n) for name, seed, n in VALIDATION]
    print(
        "| lookahead (m) | inflation (m) | replan (m) | told | "
        + " | ".join(f"{name} success / collision" for name, *_ in VALIDATION)
        + " | mean success |"
    )
    print("|---|---|---|---|" + "---|" * len(VALIDATION) + "---|")
    grid = itertools.product(
        args.lookahead, args.inflation, args.replan_distance, args.waypoint_distance
    )
    for la, infl, rd, told in grid:
        cfg = dataclasses.replace(
            PlannerConfig(), lookahead=la, inflation=infl, replan_distance=rd,
            waypoint_distance=told, kinematic=args.kinematic, mark_scan=args.mark_scan,
        )  # fmt: skip
        policy: Any = PlannedPolicy(inner, cfg)
        if args.shield:
            policy = ShieldedPolicy(policy)
        cells, succ = [], []
        for _name, sc, seed, n in suites:
            s = summarize(run_episodes(sc, policy, episodes=n, seed=seed, batch=n))
            cells.append(f"{100 * s['success_rate']:.0f}% / {100 * s['collision_rate']:.0f}%")
            succ.append(s["success_rate"])
        mean = 100 * sum(succ) / len(succ)
        head = f"| {la:g} | {infl:g} | {rd:g} | {told} | "
        print(head + " | ".join(cells) + f" | {mean:.1f}% |", flush=True)


if __name__ == "__main__":
    main()
