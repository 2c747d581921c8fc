"""Why a composed robot crashed: classify each collision of a recorded trace.

Everything is read from the trace (``daac eval ... --record DIR``): the
scans, goals and poses the robot recorded and the policy's ``lam``. Geometry
comes from the scans, so map worlds (turtlebot3-world) and shape worlds are
classified alike. For each collision:

* **danger seen**: the first step of the final run of steps whose nearest
  return was under ``DANGER_RANGE`` (the paper's c_danger, 0.5 m), and the
  time from there to the collision (``ttc_s``, seconds).
* **controller**: lambda (w_o / w_g, eq. 14) averaged over the steps from
  danger seen to the collision: ``goal`` (< 0.1: the Goal network steers;
  eq. 15 sets lambda = 0 within D_g of the goal), ``avoid`` (> 1) or
  ``mixed``; ``n/a`` for policies without a lambda. (Lambda is heavy-tailed,
  up to ~1e6 where V_o is very low, so the median over the same steps is kept too.)
* **from the start**: danger was already in view on the first scan (the
  final danger run begins at step 0): the robot never had a clear view.
* **goal distance** at the collision, and whether it was within the policy's
  D_g (``policy_params["d_close"]``), where eq. 15 hands the robot to the Goal network.

:func:`lambda_split` pools lambda over decisions the shield overrode and the
others (why a shielded robot turns away: at overrides, who ranks the allowed actions).
* **geometry** (first that applies, from the scans):

  - ``goal near a wall``: the goal being driven to lies within
    ``GOAL_WALL`` (0.45 m) of a return of the last scan;
  - ``gap < turning circle``: when danger was first seen, the nearest
    returns beside the robot (from 0.2 m behind to 0.3 m ahead), left plus
    right, were closer together than the sharpest turn's swept width,
    2 (v/w + r) = 1.02 m for Table 1;
  - ``corner``: the returns within ``NEAR`` (0.35 m) of the robot at the
    crash do not lie on one straight face (RMS distance to the best line
    over 2 cm);
  - ``thin obstacle``: the returns around the contact beam span less than
    ``THIN`` (0.15 m) sideways and the beams beside them read much farther
    (a thin wall's end, a pole);
  - ``head-on wall``: the contact beam is within 30 degrees of the heading;
  - ``side swipe``: anything else.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from daac.records import EpisodeResult, Trace

DANGER_RANGE = 0.5  # m, the paper's c_danger (section 4.1)
GOAL_WALL = 0.45  # m
NEAR = 0.35  # m from the robot centre
THIN = 0.15  # m sideways
CONTROLLERS = ("goal", "mixed", "avoid")
GOAL_LAMBDA: float = 0.1  # lambda below this: the Goal network steers
AVOID_LAMBDA: float = 1.0  # lambda above this: the Avoidance network weighs more
GEOMETRIES = (
    "goal near a wall",
    "gap < turning circle",
    "corner",
    "thin obstacle",
    "head-on wall",
    "side swipe",
)


@dataclass(frozen=True)
class Crash:
    """One classified collision."""

    scenario: str
    index: int
    policy: str
    geometry: str
    controller: str
    lam: float  # mean lambda from danger seen to the crash (nan: no lambda)
    ttc_s: float  # seconds from danger first seen to the crash
    overrides: int  # shield overrides in the episode
    lam_median: float = math.nan  # median lambda from danger seen to the crash
    from_start: bool = False  # danger already in view on the first scan
    goal_m: float = math.nan  # distance to the goal at the crash, metres
    near_goal: bool = False  # goal_m under the policy's D_g (eq. 15: lambda = 0 there)


def controller_of(lam: float) -> str:
    """Who steers at lambda ``lam``: ``goal`` (< GOAL_LAMBDA), ``avoid`` (> AVOID_LAMBDA),
    else ``mixed``."""
    return "goal" if lam < GOAL_LAMBDA else "avoid" if lam > AVOID_LAMBDA else "mixed"


def _points(scan: np.ndarray, angles: np.ndarray, range_max: float) -> np.ndarray:
    ok = np.isfinite(scan) & (scan < range_max - 1e-6)
    return np.stack([scan[ok] * np.cos(angles[ok]), scan[ok] * np.sin(angles[ok])], axis=1)


def turning_width(actions: np.ndarray, radius: float) -> float:
    """Sideways room the sharpest forward turn sweeps: 2 (v / |w| + radius), metres."""
    v, w = actions[:, 0], np.abs(actions[:, 1])
    turning = (v > 1e-9) & (w > 1e-9)
    if not turning.any():
        return 2 * radius
    return float(2 * (np.min(v[turning] / w[turning]) + radius))


def classify(result: EpisodeResult, actions: np.ndarray | None = None) -> Crash | None:
    """The classified collision of one recorded episode (None if it did not collide)."""
    t = result.trace
    if result.outcome != "collision" or t is None:
        return None
    from daac.sim import constants as C

    acts = C.ACTIONS if actions is None else np.asarray(actions, dtype=np.float64)
    angles, rmax = t.angles, t.range_max
    steps = len(t.action)
    near = t.scan[: steps + 1].min(axis=1)
    j = steps  # the last recorded state is the crash
    while j > 0 and near[j - 1] < DANGER_RANGE:
        j -= 1
    seen = min(j, steps - 1) if steps else 0
    ttc = (steps - seen) * t.dt
    lam_arr = t.policy_data.get("lam")
    if lam_arr is not None and len(lam_arr):
        window = np.asarray(lam_arr[seen:steps], dtype=np.float64)
        lam = float(np.mean(np.minimum(window, 1e6))) if len(window) else math.nan
        lam_med = float(np.median(window)) if len(window) else math.nan
        controller = controller_of(lam)
    else:
        lam, lam_med, controller = math.nan, math.nan, "n/a"
    over = t.policy_data.get("override")

    last = t.scan[-1]
    pts = _points(last, angles, rmax)
    d_g, phi = (float(v) for v in t.goal[-1])
    gx, gy = d_g * math.cos(phi), d_g * math.sin(phi)
    c = int(np.argmin(last))
    geometry = "side swipe"
    lateral = _lateral_gap(t.scan[seen], angles, rmax)
    if len(pts) and np.hypot(pts[:, 0] - gx, pts[:, 1] - gy).min() < GOAL_WALL:
        geometry = "goal near a wall"
    elif lateral < turning_width(acts, t.radius):
        geometry = "gap < turning circle"
    elif _corner(last, angles, rmax):
        geometry = "corner"
    elif _thin(last, angles, c):
        geometry = "thin obstacle"
    elif abs(angles[c]) < math.radians(30):
        geometry = "head-on wall"
    return Crash(
        scenario=result.scenario,
        index=result.index,
        policy=result.policy,
        geometry=geometry,
        controller=controller,
        lam=lam,
        ttc_s=float(ttc),
        overrides=int(np.sum(over)) if over is not None else 0,
        lam_median=lam_med,
        from_start=j == 0,
        goal_m=d_g,
        near_goal=d_g <= float(t.policy_params.get("d_close", -math.inf)),  # eq. (15)
    )


def _lateral_gap(scan: np.ndarray, angles: np.ndarray, rmax: float) -> float:
    """Nearest return left plus right among those beside the robot (-0.2 to 0.3 m ahead)."""
    ok = np.isfinite(scan) & (scan < rmax - 1e-6)
    x, y = scan[ok] * np.cos(angles[ok]), scan[ok] * np.sin(angles[ok])
    beside = (x > -0.2) & (x < 0.3)
    left, right = y[beside & (y > 0)], -y[beside & (y < 0)]
    return (left.min() if len(left) else math.inf) + (right.min() if len(right) else math.inf)


def _corner(scan: np.ndarray, angles: np.ndarray, rmax: float) -> bool:
    """The returns within NEAR do not lie on one straight face (RMS off a line > 2 cm)."""
    m = np.isfinite(scan) & (scan < min(NEAR, rmax - 1e-6))
    if m.sum() < 4:
        return False
    pts = np.stack([scan[m] * np.cos(angles[m]), scan[m] * np.sin(angles[m])], axis=1)
    pts = pts - pts.mean(axis=0)
    off_line = np.linalg.svd(pts, compute_uv=False)[-1] / math.sqrt(len(pts))
    return bool(off_line > 0.02)


def _thin(scan: np.ndarray, angles: np.ndarray, c: int) -> bool:
    """The contact cluster is narrow sideways and the beams beside it read much farther."""
    r0 = scan[c]
    lo = hi = c
    while lo > 0 and abs(scan[lo - 1] - scan[lo]) < 0.05:
        lo -= 1
    while hi < len(scan) - 1 and abs(scan[hi + 1] - scan[hi]) < 0.05:
        hi += 1
    width = r0 * abs(angles[hi] - angles[lo])
    beside = [scan[k] for k in (lo - 1, hi + 1) if 0 <= k < len(scan)]
    return width < THIN and len(beside) == 2 and min(beside) > r0 + 0.3


def lambda_split(traces: Iterable[Trace]) -> tuple[np.ndarray, np.ndarray]:
    """Lambda at the decisions the shield overrode, and at the others, pooled over ``traces``.

    Traces without a ``lam`` add nothing; without an ``override`` every decision counts
    as not overridden.
    """
    at: list[np.ndarray] = []
    rest: list[np.ndarray] = []
    for t in traces:
        lam = t.policy_data.get("lam")
        if lam is None:
            continue
        lam = np.asarray(lam, dtype=np.float64)
        ov = np.asarray(t.policy_data.get("override", np.zeros(len(lam), bool)), dtype=bool)
        at.append(lam[ov])
        rest.append(lam[~ov])
    empty = np.zeros(0)
    return (np.concatenate(at) if at else empty, np.concatenate(rest) if rest else empty)


def lambda_text(lam: np.ndarray) -> str:
    """``median M (goal / mixed / avoid: a / b / c)`` for an array of lambdas (``-`` if empty)."""
    if not len(lam):
        return "-"
    goal, avoid = int(np.sum(lam < GOAL_LAMBDA)), int(np.sum(lam > AVOID_LAMBDA))
    bins = [goal, len(lam) - goal - avoid, avoid]
    return f"median {np.median(lam):.3g} (goal / mixed / avoid: {' / '.join(map(str, bins))})"


def breakdown(crashes: list[Crash]) -> dict[str, Counter[str]]:
    """Counts by geometry, by controller, and by (geometry, controller)."""
    return {
        "geometry": Counter(c.geometry for c in crashes),
        "controller": Counter(c.controller for c in crashes),
        "both": Counter(f"{c.geometry} / {c.controller}" for c in crashes),
    }
