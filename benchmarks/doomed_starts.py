"""Which start poses no action sequence survives (a diagnosis with the map; not a policy).

    python benchmarks/doomed_starts.py turtlebot3-world --seed 200001 --episodes 50 [--steps 20]

For each run's start (as ``daac eval SCENARIO --seed S --episodes N`` draws it),
:func:`daac.eval.doomed.check_start` searches the robot's action sequences
(Table 1 unless ``--action-set``) for one the simulator would not end as a
collision within ``--steps`` decisions: the simulator's own arc and collision
test (the disc touching an obstacle after a step), and reaching the last goal
(or the per-goal step cap) first counts as surviving. Quick searches that merge
nearby poses look for a witness first; a start none of them clears is proven
doomed by pushing boxes of poses forward (:mod:`daac.eval.doomed_sets`) or searched
exhaustively, so *doomed* is a proof: every policy collides there, whatever it
sees, and the suite's collision rate cannot go below the doomed share for this
action set. A start whose exhaustive search exceeds ``--budget`` poses is listed
as *unknown*, never counted as doomed. A listed scenario (three-goals,
open-corner) repeats its episodes with other lidar noise; a start's fate does
not depend on the noise, so each listed episode is searched once and the line
says so. ``--list`` prints each non-surviving start (poses searched, the most
decisions any sequence survived).
"""

from __future__ import annotations

import argparse
import dataclasses

from daac.errors import DaacInputError
from daac.eval.doomed import DEFAULT_BUDGET, check_suite
from daac.eval.runner import frozen_episodes
from daac.sim.action_sets import action_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--only", type=int, nargs="*", help="check only these run indices")
    ap.add_argument("--action-set", default="table1", help="table1 (default) or spin-stop")
    ap.add_argument("--budget", type=int, default=DEFAULT_BUDGET, help="poses per start")
    ap.add_argument("--list", action="store_true", help="one line per start not surviving")
    args = ap.parse_args()
    if args.steps < 1:
        ap.error(f"--steps: {args.steps} decisions to search (expected >= 1)")
    try:
        robot = frozen_episodes(args.scenario, 0, args.seed).robot
        robot = dataclasses.replace(
            robot, actions=action_table(args.action_set, field="--action-set")
        )
        res = check_suite(
            args.scenario, args.episodes, args.seed, args.steps,
            only=args.only, robot=robot, budget=args.budget,
        )  # fmt: skip
    except DaacInputError as e:  # bad input: one line, no traceback
        ap.error(str(e))
    print(res.summary())
    if args.list:
        for j, r in res.results.items():
            if r.status != "survives":
                runs = [k for k, e in res.episode_of.items() if e == j]
                how = f"proof: {r.proof}, " if r.status == "doomed" else ""
                print(f"  episode {j} (runs {runs}): {r.status} ({how}{r.nodes} poses searched),"
                      f" every sequence collides by decision {r.deepest + 1}"
                      if r.status == "doomed" else
                      f"  episode {j} (runs {runs}): {r.status} ({r.nodes} poses searched),"
                      f" longest survival found {r.deepest} decisions")  # fmt: skip


if __name__ == "__main__":
    main()
