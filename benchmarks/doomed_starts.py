"""Which start poses no Table 1 action sequence survives (a diagnosis with the map; not a policy).

    python benchmarks/doomed_starts.py turtlebot3-world --seed 200001 --episodes 50 [--steps 20]

For each episode's start, a depth-first search over the robot's action
sequences (each action held ``dt``, the exact arc, the disc checked every
2 cm against the true world) looks for one that stays collision-free for
``--steps`` decisions; poses already reached (2 cm, 3 degree cells) are not
expanded again with as few steps left as a failed visit had (so the answer
is exact up to that 2 cm / 3 degree merging). A start with no such sequence
is *doomed*: every policy collides there, whatever it sees, so the suite's
collision rate cannot go below the doomed share for this action set.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from daac.eval.runner import frozen_episodes
from daac.sim.config import RobotConfig
from daac.sim.kernels import integrate_arc
from daac.sim.kernels.queries import clearance_batch


def survives(world, start, robot: RobotConfig, steps: int, budget: int = 200_000) -> bool | None:
    """True if some action sequence survives ``steps`` decisions; None if the search ran out."""
    acts = robot.action_array
    failed: dict[tuple[int, int, int], int] = {}  # cell -> most steps left that failed from it
    nodes = 0

    def ok(pose: np.ndarray, v: float, w: float) -> np.ndarray | None:
        n = max(1, math.ceil(abs(v) * robot.dt / 0.02))
        ts = robot.dt * np.arange(1, n + 1) / n
        pts = np.array([integrate_arc(*pose, v, w, float(t)) for t in ts])
        if (clearance_batch(pts[:, :2], world) <= robot.radius).any():
            return None
        return pts[-1]

    def dfs(pose: np.ndarray, left: int) -> bool:
        nonlocal nodes
        if left == 0:
            return True
        key = (round(pose[0] / 0.02), round(pose[1] / 0.02), round(pose[2] / math.radians(3)))
        if failed.get(key, -1) >= left:
            return False
        nodes += 1
        if nodes > budget:
            raise TimeoutError
        for v, w in acts:
            nxt = ok(pose, v, w)
            if nxt is not None and dfs(nxt, left - 1):
                return True
        failed[key] = max(failed.get(key, -1), left)
        return False

    try:
        return dfs(np.asarray(start, dtype=np.float64), steps)
    except TimeoutError:
        return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--only", type=int, nargs="*", help="check only these episode indices")
    args = ap.parse_args()
    sc = frozen_episodes(args.scenario, args.episodes, args.seed)
    robot = sc.robot or RobotConfig()
    idx = list(range(args.episodes)) if args.only is None else args.only
    eps = sc.episodes
    found = [survives(eps[i].world, eps[i].start, robot, args.steps) for i in idx]
    doomed = [i for i, f in zip(idx, found, strict=True) if f is False]
    unknown = [i for i, f in zip(idx, found, strict=True) if f is None]
    tail = f"; search ran out: {unknown}" if unknown else ""
    print(f"{args.scenario} seed {args.seed}: {len(doomed)} of {len(found)} starts doomed"
          f" for {args.steps} steps: {doomed}{tail}")  # fmt: skip


if __name__ == "__main__":
    main()
