"""Why a shielded robot timed out: a breakdown of recorded timeouts (validation episodes only).

    daac eval three-goals --policy daac --shield --seed 200002 --episodes 10 --record rec/tg
    daac eval three-goals --policy daac --seed 200002 --episodes 10 --record rec/tg-bare
    python benchmarks/shield_timeouts.py rec/tg [--bare rec/tg-bare] [--list]

For each timeout among the traces, the last goal's window (the steps since the
goal before it was reached, or since the start) is cut where the robot came
within ``PROGRESS`` of the closest it ever got to that goal: what follows is the
*stall*, where it made no more progress. The stall is described by what the
trace recorded (the shield's ``override`` / ``shield_tier``, the pose) and the
goal's clearance in the rebuilt world (a diagnosis may read ground truth; the
shield never does), then sorted into the first class it fits (docs/shield.md,
"Session 4", declares them):

1. ``still closing in``: the stall is under ``CLOSING`` of the window;
2. ``goal by an obstacle``: the robot came within ``NEAR`` of the goal and the
   goal is within ``GOAL_CLEAR`` of an obstacle surface;
3. ``circling``: ``LOOPS`` full turns or more within ``SPREAD`` of one place;
4. ``dithering``: the shield's override and the policy's own pick alternate on
   ``ALTERNATE`` of the stall's steps or more;
5. ``boxed in``: no action safe for ever (tier 1) on most of the stall's steps,
   within ``SPREAD`` of one place (a narrow passage, a pocket);
6. ``wandering``: it moved over more than ``SPREAD`` without progress;
7. ``other``.

``--bare DIR``: traces of the same episodes without the shield; each timeout
is listed with how the unshielded policy ended that episode (a timeout where
it collided is a crash the shield traded for a timeout).

After the classes, each folder's timeouts and successes are compared over
whole episodes (added after the first lists were read, docs/shield.md): the
share of decisions the shield overrode and, of those, the share where it
turned the robot the other way from the policy's pick (opposite signs of w),
and lambda (eq. 16) at the overridden decisions and at the others
(``daac.eval.crashes.lambda_split``: who ranks the allowed actions there). Each
listed timeout also gives the median lambda over its stall and the share of the
stall's steps with lambda > 1 (the Avoidance network weighing more).
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from daac.eval.crashes import AVOID_LAMBDA, lambda_split, lambda_text
from daac.eval.trace import load_trace
from daac.records import Trace
from daac.sim.action_sets import ACTION_SETS
from daac.sim.kernels.queries import clearance_batch

PROGRESS = 0.1  # metres: closer than the best by less than this is no progress
CLOSING = 0.25  # share of the window: a shorter stall means it was still closing in
NEAR = 1.0  # metres from the goal
GOAL_CLEAR = 0.5  # metres from the goal to the nearest obstacle surface
LOOPS = 2.0  # full turns of the heading within the stall
SPREAD = 1.0  # metres: the stall's poses within this of their mean
ALTERNATE = 0.3  # share of the stall's steps where override flips on or off
CLASSES = (
    "still closing in",
    "goal by an obstacle",
    "circling",
    "dithering",
    "boxed in",
    "wandering",
    "other",
)


def _table(tr: Trace) -> np.ndarray:
    """The action table the traced policy drove: ``spin-stop`` for a ``-spin`` setup, else Table 1.

    (The largest action index in the trace tells the two apart.)
    """
    name = (
        "spin-stop" if int(np.max(tr.action, initial=0)) >= len(ACTION_SETS["table1"]) else "table1"
    )
    return np.asarray(ACTION_SETS[name], dtype=np.float64)


def stall_of(tr: Trace) -> dict[str, Any]:
    """The last goal's window and its stall, with what describes them."""
    gi = np.asarray(tr.goal_index)
    steps = len(tr.action)
    start = int(np.flatnonzero(gi[:-1] != gi[-1])[-1] + 1) if np.any(gi[:-1] != gi[-1]) else 0
    dist = np.asarray(tr.goal[start : steps + 1, 0], dtype=np.float64)
    best = float(dist.min())
    s = start + int(np.flatnonzero(dist <= best + PROGRESS)[0])
    window, stall = steps - start, steps - s
    pose = np.asarray(tr.pose[s : steps + 1], dtype=np.float64)
    yaw = np.unwrap(pose[:, 2])
    spread = float(np.hypot(*(pose[:, :2] - pose[:, :2].mean(0)).T).max()) if len(pose) else 0.0
    data = tr.policy_data
    n = max(stall, 1)
    ov = np.asarray(data.get("override", np.zeros(steps, bool)), dtype=bool)[s:steps]
    tiers = np.asarray(data.get("shield_tier", np.ones(steps, np.int64)))[s:steps]
    lam = np.asarray(data.get("lam", np.full(steps, np.nan)), dtype=np.float64)[s:steps]
    goal = np.asarray(tr.goals, dtype=np.float64)[min(int(gi[-1]), len(tr.goals) - 1)]
    world = tr.world.to_world()
    return {
        "goal": int(gi[-1]),
        "window": window,
        "stall": stall,
        "best": best,
        "end": float(dist[-1]),
        "goal_clear": float(clearance_batch(goal[None], world)[0]),
        "loops": abs(float(yaw[-1] - yaw[0])) / (2 * math.pi) if len(yaw) else 0.0,
        "spread": spread,
        "path": float(np.hypot(*np.diff(pose[:, :2], axis=0).T).sum()) if len(pose) > 1 else 0.0,
        "override": float(ov.mean()) if stall else 0.0,
        "alternate": float(np.count_nonzero(ov[1:] != ov[:-1]) / n),
        "tier": {int(k): float(np.mean(tiers == k)) for k in (1, 2, 3, 0)} if stall else {},
        "min_clear": float(np.asarray(tr.clearance[s:]).min()),
        "lam": float(np.median(lam)) if stall else math.nan,
        "lam_avoid": float(np.mean(lam > AVOID_LAMBDA)) if stall else math.nan,
    }


def classify(d: dict[str, Any]) -> str:
    """The first class of the module docstring that the stall ``d`` fits."""
    if d["stall"] < CLOSING * d["window"]:
        return "still closing in"
    if d["best"] <= NEAR and d["goal_clear"] <= GOAL_CLEAR:
        return "goal by an obstacle"
    if d["loops"] >= LOOPS and d["spread"] <= SPREAD:
        return "circling"
    if d["alternate"] >= ALTERNATE:
        return "dithering"
    if d["tier"].get(1, 1.0) < 0.5 and d["spread"] <= SPREAD:
        return "boxed in"
    if d["spread"] > SPREAD:
        return "wandering"
    return "other"


def overrides(traces: list[Trace], actions: np.ndarray) -> tuple[float, float]:
    """(overridden share of the decisions, share of those turning against the policy's pick)."""
    n = ov = opp = 0
    for t in traces:
        o = np.asarray(t.policy_data.get("override", np.zeros(len(t.action), bool)), dtype=bool)
        prop = np.asarray(t.policy_data.get("proposed", t.action), dtype=np.int64)
        w_run, w_prop = np.sign(actions[t.action, 1]), np.sign(actions[prop, 1])
        n, ov, opp = n + len(o), ov + int(o.sum()), opp + int(np.sum(o & (w_run * w_prop < 0)))
    return ov / max(n, 1), opp / max(ov, 1)


def breakdown(dirs: list[str], bare: list[str] | None = None, show: bool = False) -> Counter[str]:
    """Print (and return) the classes of the timeouts in ``dirs``' traces."""
    counts: Counter[str] = Counter()
    for k, folder in enumerate(dirs):
        files = sorted(Path(folder).glob("*.npz"))
        traces = [t for t in (load_trace(f).trace for f in files) if t is not None]
        other: dict[int, str] = {}
        if bare:
            for f in sorted(Path(bare[k]).glob("*.npz")):
                t = load_trace(f).trace
                if t is not None:
                    other[t.index] = t.outcome
        outs = Counter(t.outcome for t in traces)
        here: Counter[str] = Counter()
        for t in traces:
            if t.outcome != "timeout":
                continue
            d = stall_of(t)
            c = classify(d)
            here[c] += 1
            if show:
                tiers = " ".join(f"t{a}:{b:.0%}" for a, b in d["tier"].items() if b)
                alone = f", alone: {other.get(t.index, '?')}" if bare else ""
                print(f"  #{t.index}: {c}; goal {d['goal'] + 1}, stall {d['stall']}/{d['window']}"
                      f" steps, best {d['best']:.2f} m, end {d['end']:.2f} m, goal clear"
                      f" {d['goal_clear']:.2f} m, loops {d['loops']:.1f}, spread"
                      f" {d['spread']:.2f} m, override {d['override']:.0%}, alternate"
                      f" {d['alternate']:.0%}, {tiers}, min clear {d['min_clear']:.2f} m,"
                      f" stall lambda median {d['lam']:.3g} (> 1 on {d['lam_avoid']:.0%})"
                      f"{alone}")  # fmt: skip
        counts.update(here)
        name = traces[0].scenario if traces else folder
        kinds = ", ".join(f"{c} {here[c]}" for c in CLASSES if here[c]) or "none"
        ends = ", ".join(f"{o} {v}" for o, v in sorted(outs.items()))
        print(f"{name} ({folder}): {len(traces)} episodes, {ends}; timeouts: {kinds}", flush=True)
        if traces:
            acts = _table(max(traces, key=lambda t: int(np.max(t.action, initial=0))))
            for o in ("timeout", "success"):
                these = [t for t in traces if t.outcome == o]
                share, back = overrides(these, acts)
                at, rest = lambda_split(these)
                label = "successes" if o == "success" else "timeouts"
                print(f"    {label}: overridden {share:.1%} of decisions, {back:.0%} of those"
                      " turning against the policy's pick; lambda at the overrides"
                      f" {lambda_text(at)}, elsewhere {lambda_text(rest)}")  # fmt: skip
        if bare:
            alone = Counter(other.get(t.index, "?") for t in traces if t.outcome == "timeout")
            print("    the timeouts without the shield: "
                  + ", ".join(f"{o} {v}" for o, v in sorted(alone.items())))  # fmt: skip
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="folders of traces (daac eval --record)")
    ap.add_argument("--bare", nargs="+", help="the same episodes without the shield, per folder")
    ap.add_argument("--list", action="store_true", help="one line per timeout")
    args = ap.parse_args()
    if args.bare and len(args.bare) != len(args.dirs):
        ap.error("--bare needs one folder per traces folder")
    total = breakdown(args.dirs, args.bare, args.list)
    if len(args.dirs) > 1:
        print("all: " + ", ".join(f"{c} {total[c]}" for c in CLASSES if total[c]))


if __name__ == "__main__":
    main()
