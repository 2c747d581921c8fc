"""Why a policy behind the planner failed: each collision and timeout of recorded traces.

    daac eval turtlebot3-world --policy daac --planner astar --shield --seed 200001 \\
        --episodes 50 --record rec/tb3
    python benchmarks/planner_failures.py rec/tb3 --scenario turtlebot3-world --seed 200001 [--list]

Collisions are classified by :func:`daac.eval.crashes.classify` (geometry x the
controller in charge) plus *when*: ``start`` if within the first
``START_STEPS`` decisions. Timeouts are classified from the trace and the
true map (a costmap of each episode's whole world, rebuilt from the scenario, with
any obstacles the planner's map lacks; a diagnosis, not
something the robot sees), first that applies:

* ``no path``: the planner handed out no waypoint for most of the episode;
* ``near goal``: the robot ended within ``NEAR_GOAL`` of the goal (eq. 15's
  D_g zone: the Goal network steering, the goal by a wall);
* ``wedged``: the robot moved less than ``STUCK_M`` net over the last
  quarter while the shield overrode over half of its steps (it holds the
  robot against a wall);
* ``loops``: it drove more than ``LOOPS`` times the planned path's length
  (from the start) and is not there: it circles, the path not followed;
* ``narrow passage``: where the robot spent the last quarter of the episode,
  the map's free width (twice the clearance there) is under the sharpest
  turn's swept width, 2 (v/w + r);
* ``slow``: anything else (still making progress when time ran out).

With ``--doomed``, a collision whose start no action sequence survives for
20 decisions (:func:`daac.eval.doomed.check_start`, the true map, the episode's
goals) is ``doomed start`` (an exhaustive search's proof; a start whose search
ran out stays in its class above).

Per failure (``--list``): outcome, class, steps, the net motion of the last
quarter, the shield override share, the final distance to the goal.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import Counter
from pathlib import Path

import numpy as np

from daac.eval.crashes import classify, turning_width
from daac.eval.doomed import check_start
from daac.eval.runner import frozen_episodes
from daac.eval.trace import load_trace
from daac.planning import Costmap, CostmapCache, PlannerConfig
from daac.records import EpisodeResult
from daac.sim.action_sets import action_table
from daac.sim.world import World

START_STEPS = 10  # decisions: a collision this early is the start pose's
NEAR_GOAL = 1.0  # m: the seek setup's D_g
STUCK_M = 0.5  # m of net motion over the last quarter
LOOPS = 2.0  # driven / planned length


def classify_failure(
    r: EpisodeResult, costmap: Costmap, acts: np.ndarray
) -> tuple[str, dict[str, float]]:
    """(class, figures) of one failed episode of a robot with action table ``acts``."""
    t = r.trace
    assert t is not None
    steps = len(t.action)
    q0 = max(0, steps - max(1, steps // 4))
    pose = t.pose
    goal = t.goals[min(int(t.goal_index[-1]), len(t.goals) - 1)]
    over = t.policy_data.get("override")
    share = float(np.mean(over[q0:])) if over is not None and steps else 0.0
    net = float(np.hypot(*(pose[-1, :2] - pose[q0, :2])))
    dist = float(np.hypot(*(pose[-1, :2] - goal)))
    wp = t.policy_data.get("waypoint")
    figs = {"steps": steps, "net_last_quarter_m": net, "override_share": share, "goal_m": dist}
    if r.outcome == "collision":
        c = classify(r, acts)
        assert c is not None
        when = "start" if steps <= START_STEPS else "run"
        figs["lam"] = c.lam
        return f"collision: {c.geometry} / {c.controller} / {when}", figs
    tail = pose[q0:, :2]
    cells = [costmap.cell(p) for p in tail]
    width = 2 * float(np.median([costmap.clearance[c] for c in cells]))
    sweep = turning_width(acts, t.radius)
    figs["free_width_m"] = width
    driven = float(np.hypot(*np.diff(pose[:, :2], axis=0).T).sum())
    planned = costmap.plan(pose[0, :2], goal)
    length = float(np.hypot(*np.diff(planned, axis=0).T).sum()) if planned is not None else 0.0
    figs["driven_over_planned"] = driven / length if length > 0 else float("nan")
    if wp is not None and np.mean(np.isnan(wp[:, 0])) > 0.5:
        return "timeout: no path", figs
    if dist < NEAR_GOAL:
        return "timeout: near goal", figs
    if net < STUCK_M and share > 0.5:
        return "timeout: wedged (shield holds)", figs
    if length > 0 and driven > LOOPS * length:
        return "timeout: loops", figs
    if width < sweep:
        return "timeout: narrow passage", figs
    return "timeout: slow", figs


def true_costmap(world: World, cache: CostmapCache) -> Costmap:
    """The costmap of ``world`` itself (the unmapped suites' clutter included: each of
    their episodes has its own), built once per world in ``cache``."""
    return cache.get(world)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="folders of recorded traces (daac eval --record)")
    ap.add_argument("--scenario", required=True, help="the scenario the traces ran")
    ap.add_argument("--seed", type=int, required=True, help="the seed of the recorded eval")
    ap.add_argument("--action-set", default="table1", help="the robot's action set")
    ap.add_argument("--doomed", action="store_true", help="mark collisions on doomed starts")
    ap.add_argument("--list", action="store_true", help="also print every failure")
    args = ap.parse_args()
    for d in args.dirs:
        files = sorted(Path(d).glob("*.npz"))
        results = [load_trace(f) for f in files]
        n = max((r.index for r in results), default=-1) + 1
        sc = frozen_episodes(args.scenario, n, args.seed)
        maps = CostmapCache(PlannerConfig())  # one per world: a map suite shares one
        acts = action_table(args.action_set, field="--action-set")
        acts = np.asarray(acts, dtype=np.float64)
        counts: Counter[str] = Counter()
        outcomes: Counter[str] = Counter(r.outcome for r in results)
        for r in results:
            if r.outcome == "success":
                continue
            ep = sc.episodes[r.index]
            cls, figs = classify_failure(r, true_costmap(ep.world, maps), acts)
            if args.doomed and r.outcome == "collision":
                robot = dataclasses.replace(sc.robot, actions=tuple(map(tuple, acts.tolist())))
                found = check_start(
                    ep.world, ep.start, robot, 20, ep.goals, goal_cap=sc.max_steps_per_goal
                )
                if found.status == "doomed":
                    cls = "collision: doomed start"
            counts[cls] += 1
            if args.list:
                fig = ", ".join(
                    f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in figs.items()
                )
                print(f"  #{r.index} start {np.round(ep.start, 2).tolist()}: {cls} ({fig})")
        told = ", ".join(f"{k} {v}" for k, v in outcomes.items())
        print(f"{d}: {len(results)} episodes, {told}")
        for cls, k in sorted(counts.items()):
            print(f"  {k:3d}  {cls}")


if __name__ == "__main__":
    main()
