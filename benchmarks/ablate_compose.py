"""Ablation of DAAC's open and tunable choices, on validation episodes only.

    python benchmarks/ablate_compose.py [--avoid avoid-margin runs/X/final] \
        [--d-l 2 0] [--c-t 1] [--k-d 4] [--d-g 0 0.3 0.6 1 1.5 2] [--episodes 100] \
        [--goal goal] [--action-set table1] [--no-stop] [--hold-turn] [--bookstore] \
        [--dense] [--shield [ACTIONSET]] [--planner] [--maps-only]

Crosses every value given for the Avoidance network (a shipped name or a
checkpoint folder), the eq. (18) clip d_l (0 = raw scan), c_T and k_D of
eq. (16) and D_g of eq. (15), and runs DAAC with the Goal network (``--goal``,
shipped ``goal`` by default) on a robot with the action set both were trained on
(``--action-set``, Table 1 by default; ``--no-stop`` leaves its stop out of
eq. (17)'s argmax, as ``Setup.may_stop = False`` does; ``--hold-turn`` keeps an
in-place turn's direction until the robot moves, as ``Setup.hold_turn``), on:
cluttered rooms from seed 200000 (the benchmark uses 100000), turtlebot3-world
pairs from seed 200001 (benchmark: 0), and 10 runs each of three-goals and
open-corner with lidar noise from seeds 200002 / 200003 (benchmark: 0; the rooms
themselves are the benchmark's, so those two suites are not held out); ``--bookstore``
adds bookstore pairs from seed 200004 (benchmark: 0), the fifth validation set of the
default-setup rule (docs/TRAINING.md); ``--dense`` adds cluttered-dense rooms from seed
200000 (the session-4 shield diagnosis set). ``--shield`` runs every combination behind
the safety shield; ``--shield spin-stop`` behind the shield with that set's extra actions
as recovery (docs/shield.md, "Session 5"); ``--planner`` puts the A* planner in front
(its waypoints are DAAC's goals) and ``--maps-only`` keeps the map suites only
(turtlebot3-world, and bookstore with ``--bookstore``). Prints one markdown row per combination:
success / collision per suite, the mean success over the suites and the collisions summed.
The constants of the composition setups (``daac.eval.factory.SETUPS``) were chosen from
its output (docs/RESULTS.md).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

from daac.agents.checkpoint import load_checkpoint
from daac.agents.networks import DuelingNet
from daac.agents.pretrained import SHIPPED, load_weights
from daac.compose import DAAC, Composer, TorchQModel
from daac.eval.metrics import summarize
from daac.eval.planned import with_planner
from daac.eval.policy import ComposedPolicy, Policy
from daac.eval.runner import frozen_episodes, run_episodes
from daac.eval.validation import VALIDATION_SETS
from daac.safety.policy import ShieldedPolicy
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS
from daac.sim.config import RobotConfig

# (set, its seed, repeats): None = --episodes generated episodes; three-goals and
# open-corner are the benchmark's rooms with other lidar-noise draws
SUITES = tuple(
    (n, VALIDATION_SETS[n].seed, reps)
    for n, reps in (
        ("cluttered", None),
        ("turtlebot3-world", None),
        ("three-goals", VALIDATION_SETS["three-goals"].episodes),
        ("open-corner", VALIDATION_SETS["open-corner"].episodes),
    )
)
BOOKSTORE = ("bookstore", 200_004, None)  # --bookstore: the default rule's fifth set
DENSE = ("cluttered-dense", 200_000, None)  # --dense: the shield diagnosis set


def skill_net(spec: str, kind: str = "avoid", actions: object = None) -> DuelingNet:
    """A shipped network by name, or one from a checkpoint folder, trained on ``actions``."""
    if spec in SHIPPED:
        return load_weights(spec, expect_actions=actions)[0]
    return load_checkpoint(Path(spec), expect_kind=kind, expect_actions=actions)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avoid", nargs="+", default=["avoid-margin"], help="names or folders")
    ap.add_argument("--d-l", type=float, nargs="+", default=[C.D_L], help="0 = raw scan")
    ap.add_argument("--c-t", type=float, nargs="+", default=[C.C_T_COMPOSE])
    ap.add_argument("--k-d", type=float, nargs="+", default=[C.K_D])
    ap.add_argument("--d-g", type=float, nargs="+", default=[0.0, 0.3, 0.6, 1.0, 1.5, 2.0])
    ap.add_argument("--episodes", type=int, default=100, help="generated episodes per suite")
    ap.add_argument("--goal", default="goal", help="Goal network: a shipped name or a folder")
    ap.add_argument("--action-set", default="table1", choices=sorted(ACTION_SETS))
    ap.add_argument("--no-stop", action="store_true", help="eq. (17) never picks stop")
    ap.add_argument("--hold-turn", action="store_true", help="in-place turns keep direction")
    ap.add_argument("--bookstore", action="store_true", help="add bookstore pairs, seed 200004")
    ap.add_argument("--dense", action="store_true", help="add cluttered-dense, seed 200000")
    ap.add_argument(
        "--shield",
        nargs="?",
        const="",
        default=None,
        help="behind the shield; with an action set, its extra actions as recovery",
    )
    ap.add_argument("--planner", action="store_true", help="the A* planner in front")
    ap.add_argument("--maps-only", action="store_true", help="only the suites with a map")
    args = ap.parse_args()
    suite_list = (*SUITES, *((BOOKSTORE,) if args.bookstore else ()))
    suite_list = (*suite_list, *((DENSE,) if args.dense else ()))
    if args.maps_only:
        suite_list = tuple(x for x in suite_list if x[0] in ("turtlebot3-world", "bookstore"))
    actions = ACTION_SETS[args.action_set]
    stop = tuple(i for i, a in enumerate(actions) if a == (0.0, 0.0)) if args.no_stop else ()
    goal = TorchQModel(skill_net(args.goal, "goal", actions))
    suites = [
        (frozen_episodes(name, args.episodes, seed) if reps is None else name, seed, reps)
        for name, seed, reps in suite_list
    ]
    head = ["avoid", "d_l (m)", "c_T", "k_D", "D_g (m)"]
    print("| " + " | ".join(head + [f"{n} success / collision" for n, _, _ in suite_list]), end="")
    print(" | mean success | collisions |")
    print("|---" * (len(head) + len(suite_list) + 2) + "|")
    for spec in args.avoid:
        avoid = TorchQModel(skill_net(spec, "avoid", actions))
        for d_l, c_t, k_d, d_g in itertools.product(args.d_l, args.c_t, args.k_d, args.d_g):
            rule = DAAC(k_d=k_d, c_t=c_t, d_close=d_g)
            composer = Composer(goal, avoid, rule, d_l=d_l or None, exclude=stop)
            pol: Policy = ComposedPolicy(composer, actions=actions, hold_turn=args.hold_turn)
            if args.planner:
                pol = with_planner(pol, "astar")
            if args.shield is not None:
                acts = ACTION_SETS[args.shield] if args.shield else actions
                pol = ShieldedPolicy(pol, RobotConfig(actions=acts))
            cells, succ, crashes = [], [], 0
            for sc, seed, reps in suites:
                n = args.episodes if reps is None else reps
                results = run_episodes(sc, pol, episodes=n, seed=seed)
                s = summarize(results)
                cells.append(f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}")
                succ.append(s["success_rate"])
                crashes += sum(r.outcome == "collision" for r in results)
            clip = f"{d_l:g}" if d_l else "none"
            row = [spec, clip, f"{c_t:g}", f"{k_d:g}"]
            print("| " + " | ".join([*row, f"{d_g:g}", *cells]), end="")
            print(f" | {sum(succ) / len(succ):.1%} | {crashes} |", flush=True)


if __name__ == "__main__":
    main()
