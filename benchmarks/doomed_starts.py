"""Which start poses no Table 1 action sequence survives (a diagnosis with the map; not a policy).

    python benchmarks/doomed_starts.py turtlebot3-world --seed 200001 --episodes 50 [--steps 20]

For each episode's start, a depth-first search over the robot's action
sequences (each action held ``dt``, the exact arc, the disc checked every
2 cm against the true world) looks for one that stays collision-free for
``--steps`` decisions; poses already reached (2 cm, 3 degree cells) are not
expanded twice. A start with no such sequence is *doomed*: every policy
collides there, whatever it sees, so the suite's collision rate cannot go
below the doomed share for this action set.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from daac.eval.runner import frozen_episodes
from daac.sim.config import RobotConfig
from daac.sim.kernels import integrate_arc
from daac.sim.kernels.queries import clearance_batch


def survives(world, start, robot: RobotConfig, steps: int, budget: int = 200_000) -> bool:
    acts = robot.action_array
    seen: set[tuple[int, int, int]] = set()
    nodes = 0

    def ok(pose: np.ndarray, v: float, w: float) -> np.ndarray | None:
        n = max(1, math.ceil(abs(v) * robot.dt / 0.02))
        ts = robot.dt * np.arange(1, n + 1) / n
        pts = np.array([integrate_arc(*pose, v, w, float(t)) for t in ts])
        if (clearance_batch(pts[:, :2], world) <= robot.radius).any():
            return None
        return pts[-1]

    def dfs(pose: np.ndarray, depth: int) -> bool:
        nonlocal nodes
        if depth == steps:
            return True
        key = (round(pose[0] / 0.02), round(pose[1] / 0.02), round(pose[2] / math.radians(3)))
        if key in seen or nodes > budget:
            return False
        seen.add(key)
        nodes += 1
        return any((nxt := ok(pose, v, w)) is not None and dfs(nxt, depth + 1) for v, w in acts)

    return dfs(np.asarray(start, dtype=np.float64), 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--steps", type=int, default=20)
    args = ap.parse_args()
    sc = frozen_episodes(args.scenario, args.episodes, args.seed)
    robot = sc.robot or RobotConfig()
    doomed = [i for i, ep in enumerate(sc.episodes[: args.episodes])
              if not survives(ep.world, ep.start, robot, args.steps)]  # fmt: skip
    print(f"{args.scenario} seed {args.seed}: {len(doomed)} of {args.episodes} starts doomed"
          f" for {args.steps} steps: {doomed}")  # fmt: skip


if __name__ == "__main__":
    main()
