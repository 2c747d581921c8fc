"""The planner's decision time with and without the obstacle layer (``mark_scan``).

python benchmarks/mark_scan_speed.py [--suite bookstore-unmapped] [--episodes 8] [--runs 5]

A blind seeker (turn towards the waypoint, else straight; no network, so the
time is the planner's) behind ``PlannedPolicy`` on the first episodes of seed
123, batch 1, noise on. Prints, per setting, the median over ``--runs`` runs
of the mean time of one ``act`` per robot (the runner's ``decision_ms``,
which includes planning and replanning), and the median time of one
``ScanMarks.mark`` call on the scans of one episode.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from daac.eval.planned import PlannedPolicy
from daac.eval.runner import run_episodes
from daac.planning import Costmap, PlannerConfig
from daac.planning.marking import ScanMarks
from daac.sim.builtin import load_scenario


class Seeker:
    """Sharp turn towards the goal bearing beyond 0.3 rad, else straight (Table 1 actions)."""

    name = "seeker"

    def reset(self, num: int) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        phi = obs["goal"][:, 1]
        return np.select([phi > 0.3, phi < -0.3], [3, 4], 0).astype(np.int64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="bookstore-unmapped")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    sc = load_scenario(args.suite)
    for on in (False, True):  # the first run of each also compiles (numba cache): dropped
        times = []
        for _ in range(args.runs + 1):
            policy = PlannedPolicy(Seeker(), PlannerConfig(mark_scan=on), sc.lidar)
            res = run_episodes(sc, policy, episodes=args.episodes, seed=123, batch=1)
            steps = sum(r.steps for r in res)
            times.append(sum(r.decision_ms * r.steps for r in res) / steps)
        print(f"mark_scan={on}: {statistics.median(times[1:]):.3f} ms per decision"
              f" (median of {args.runs} runs of {args.episodes} episodes)")  # fmt: skip
    (res,) = run_episodes(sc, PlannedPolicy(Seeker()), episodes=1, seed=123, record=True)
    assert res.trace is not None
    ep = sc.episode(0, np.random.default_rng([123, 0]))
    base = Costmap(ep.planner_world, PlannerConfig())
    per = []
    for _ in range(args.runs):
        marks = ScanMarks(base, sc.lidar)
        t0 = time.perf_counter()
        for pose, scan in zip(res.trace.pose, res.trace.scan, strict=True):
            marks.mark(pose, scan)
        per.append((time.perf_counter() - t0) * 1e3 / len(res.trace.pose))
    print(f"ScanMarks.mark: {statistics.median(per):.3f} ms per scan (median of {args.runs} runs"
          f" over the {len(res.trace.pose)} scans of episode 0)")  # fmt: skip


if __name__ == "__main__":
    main()
