"""A safety shield over any discrete-action policy: only the scan and the robot model.

Before an action runs, the shield checks it on the current lidar scan with the
known kinematics (each action (v, w) is held for ``robot.dt``, the exact arc
of :func:`daac.sim.kernels.integrate_arc`, the robot a disc of
``robot.radius``):

* **Allowed.** Action k is allowed if the disc stays more than ``margin`` from
  every scan return (a) along its own step and (b) along at least one
  *escape* held for ``horizon`` seconds from the pose the step ends in. The
  escapes are the sharpest left and right turns (Table 1: a4 / a5, a 0.33 m
  radius: the least room a robot that cannot stop needs; a clear full
  circle is clear for ever); if the set has an action with v = 0 (stop, rotate in place),
  staying put is an escape too, safe for ever once (a) holds, so the horizon
  does not matter then.
* **Choice.** If the policy's action is allowed it runs unchanged; otherwise
  the best allowed action by the policy's own ranking (``rank`` (N, K),
  higher is better: DAAC's fused Q) or, without a ranking, the allowed
  action nearest to the policy's in (v / v_max, w / w_max). If no action is
  allowed, the actions whose path (the step, then the best escape) touches a
  return latest play the part of the allowed ones, and among them those
  keeping the widest berth over the step and the escape's first second
  (``BERTH_WINDOW``), within ``BERTH_TOL`` = 1 mm; the ranking decides the rest.
* **Scan only.** Returns at or beyond ``range_max`` and non-finite ones are
  "nothing there". Nothing else is read: no map, no pose, no memory between
  decisions. What the lidar cannot see (the 90 degrees behind a 270 degree
  scan, gaps between beams) is covered only by ``margin``.

The core is one numba kernel over a batch, torch-free (``daac.runtime`` reuses
it). Imports: ``daac.sim`` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import integrate_arc

# Chosen on validation episodes by benchmarks/shield_validate.py with the rule
# declared in docs/shield.md (before the runs); never on the benchmark suites.
SHIELD_MARGIN: float = 0.02  # metres
# seconds each escape is held: a quarter circle of Table 1's sharpest turn (0.3 rad/s),
# the least that turns a robot heading into a wall parallel to it (docs/shield.md)
SHIELD_HORIZON: float = math.pi / 2 / 0.3
SAMPLE_SPACING: float = 0.02  # metres between checked disc centres along a path
BERTH_TOL: float = 0.001  # metres: berths this close are equal (the ranking decides)
BERTH_WINDOW: float = 1.0  # seconds of the escape the fallback's berth looks at


@dataclass(frozen=True)
class ShieldConfig:
    """What the shield checks.

    Attributes:
        margin: metres; an action is allowed only if the disc keeps more than
            this from every scan return along its step and an escape.
        horizon: seconds each escape is held after the step.
        sample_spacing: metres between the checked disc centres along a path
            (at most this far apart; the sim's 0.2 s step is 8 cm at 0.4 m/s).
    """

    margin: float = SHIELD_MARGIN
    horizon: float = SHIELD_HORIZON
    sample_spacing: float = SAMPLE_SPACING

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"shield margin must be >= 0 m, got {self.margin}")
        if not (math.isfinite(self.horizon) and self.horizon >= 0):
            raise ValueError(f"shield horizon must be >= 0 s, got {self.horizon}")
        if not (math.isfinite(self.sample_spacing) and self.sample_spacing > 0):
            raise ValueError(f"shield sample_spacing must be > 0 m, got {self.sample_spacing}")


@dataclass
class ShieldDecision:
    """One batch of shielded decisions.

    Attributes:
        action: the action that runs (N,) int64.
        override: True where it differs from the policy's (N,).
        allowed: which actions passed the check (N, K).
        ttc: time to danger of each action (N, K), s: how long the disc keeps
            more than ``margin`` from every return along the action's step and
            its best escape; ``dt + horizon`` (inf with a stationary escape)
            for an allowed action.
        fallback: True where no action was allowed (N,).
    """

    action: np.ndarray
    override: np.ndarray
    allowed: np.ndarray
    ttc: np.ndarray
    fallback: np.ndarray


def _path(v: float, w: float, duration: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Poses (S, 3) and times (S,) along (v, w) held from the origin, at most ``spacing`` apart."""
    length = abs(v) * duration
    s = max(1, math.ceil(length / spacing - 1e-9))
    times = duration * np.arange(1, s + 1) / s
    poses = np.array([integrate_arc(0.0, 0.0, 0.0, v, w, float(t)) for t in times])
    return poses, times


def escape_actions(actions: np.ndarray) -> tuple[list[int], bool]:
    """The moving escapes (sharpest left, sharpest right turn) and whether stopping is one.

    Holding the sharpest turn keeps a robot that cannot stop in the least
    room (a circle of radius v / w: Table 1's a4 / a5, 0.33 m), and a
    clear circle is clear for ever; a set with a v = 0 action (stop,
    rotate in place) can stay where its step ends.
    """
    v, w = actions[:, 0], actions[:, 1]
    moving = np.abs(v) > 1e-12
    curv = np.where(moving, w / np.where(moving, np.abs(v), 1.0), 0.0)
    esc = []
    if np.any(moving & (w > 0)):
        esc.append(int(np.argmax(np.where(moving & (w > 0), curv, -np.inf))))
    if np.any(moving & (w < 0)):
        esc.append(int(np.argmin(np.where(moving & (w < 0), curv, np.inf))))
    return esc, bool(np.any(~moving))


class Shield:
    """The shield for one robot model and lidar (see the module docs)."""

    def __init__(
        self, robot: RobotConfig, lidar: LidarConfig, config: ShieldConfig | None = None
    ) -> None:
        self.robot, self.lidar = robot, lidar
        self.config = cfg = config or ShieldConfig()
        acts = robot.action_array
        self.actions = acts
        k = len(acts)
        dt = float(robot.dt)
        esc, self.can_stay = escape_actions(acts)
        self.escapes = esc

        firsts = [_path(v, w, dt, cfg.sample_spacing) for v, w in acts]
        s1 = max(len(t) for _, t in firsts)
        first = np.zeros((k, s1, 3))
        t1 = np.zeros((k, s1))
        for i, (p, t) in enumerate(firsts):  # pad by repeating the end pose
            first[i] = np.concatenate([p, np.repeat(p[-1:], s1 - len(p), axis=0)])
            t1[i] = np.concatenate([t, np.repeat(t[-1:], s1 - len(t))])
        conts = [
            _path(float(acts[e, 0]), float(acts[e, 1]), cfg.horizon, cfg.sample_spacing)
            for e in esc
        ]
        s2 = max((len(t) for _, t in conts), default=1)
        cont = np.zeros((k, len(esc), s2, 2))
        t2 = np.zeros((len(esc), s2))
        end = first[:, -1, :]  # (K, 3) pose after one step
        c, s = np.cos(end[:, 2])[:, None], np.sin(end[:, 2])[:, None]
        for j, (p, t) in enumerate(conts):
            p = np.concatenate([p, np.repeat(p[-1:], s2 - len(p), axis=0)])
            cont[:, j, :, 0] = end[:, 0:1] + c * p[:, 0] - s * p[:, 1]
            cont[:, j, :, 1] = end[:, 1:2] + s * p[:, 0] + c * p[:, 1]
            t2[j] = dt + np.concatenate([t, np.repeat(t[-1:], s2 - len(t))])
        self._first = np.ascontiguousarray(first[..., :2])
        self._cont = np.ascontiguousarray(cont)
        self._t1, self._t2 = t1, t2
        # escape samples within BERTH_WINDOW s of the step's end (the fallback's berth)
        self._near_s = int(np.sum(t2[0] <= dt + BERTH_WINDOW)) if len(esc) else 0
        self.never = math.inf if self.can_stay else dt + cfg.horizon
        pts = np.concatenate([self._first.reshape(-1, 2), self._cont.reshape(-1, 2)])
        # beyond this range no return can come within radius + margin of any checked centre
        self._reach = float(np.hypot(pts[:, 0], pts[:, 1]).max()) + robot.radius + cfg.margin
        self._cos = np.cos(lidar.angles)
        self._sin = np.sin(lidar.angles)
        vmax = max(float(np.abs(acts[:, 0]).max()), 1e-9)
        wmax = max(float(np.abs(acts[:, 1]).max()), 1e-9)
        self._vw = np.ascontiguousarray(acts / np.array([vmax, wmax]))
        self._one: tuple[np.ndarray, ...] | None = None  # decide_one's buffers

    def decide(
        self, scan: np.ndarray, proposed: np.ndarray, rank: np.ndarray | None = None
    ) -> ShieldDecision:
        """Shield the policy's ``proposed`` actions (N,) given scans (N, beams) in metres."""
        scan = np.ascontiguousarray(scan, dtype=np.float64)
        if scan.ndim != 2 or scan.shape[1] != self.lidar.beams:
            raise ValueError(f"scan must be (N, {self.lidar.beams}), got {scan.shape}")
        n, k = scan.shape[0], len(self.actions)
        prop = np.asarray(proposed, dtype=np.int64).reshape(-1)
        if prop.shape != (n,) or (n and (prop.min() < 0 or prop.max() >= k)):
            raise ValueError(f"proposed must be ({n},) actions in [0, {k})")
        has_rank = rank is not None
        r = (
            np.ascontiguousarray(rank, dtype=np.float64)
            if has_rank
            else np.zeros((n, k), dtype=np.float64)
        )
        if r.shape != (n, k):
            raise ValueError(f"rank must be ({n}, {k}), got {r.shape}")
        action = np.empty(n, dtype=np.int64)
        allowed = np.empty((n, k), dtype=np.bool_)
        ttc = np.empty((n, k))
        fallback = np.empty(n, dtype=np.bool_)
        _shield_kernel(
            scan, self._cos, self._sin, float(self.lidar.range_max), self._reach,
            self._first, self._t1, self._cont, self._t2, bool(self.can_stay), float(self.never),
            float(self.robot.radius), float(self.config.margin), BERTH_TOL, self._near_s,
            prop, r, has_rank, self._vw, action, allowed, ttc, fallback,
        )  # fmt: skip
        return ShieldDecision(action, action != prop, allowed, ttc, fallback)

    def decide_one(self, scan: np.ndarray, proposed: int, rank: np.ndarray | None = None) -> int:
        """The action that runs for one robot: :meth:`decide` at batch 1 without its overhead.

        ``scan`` (beams,) float64 metres, ``rank`` (K,) or None. The same kernel
        and the same result as ``decide(scan[None], [proposed], rank[None]).action[0]``;
        the buffers are the shield's own, so one thread per Shield.
        """
        k = len(self.actions)
        buf = self._one
        if buf is None:
            buf = self._one = (
                np.empty((1, self.lidar.beams)), np.zeros(1, dtype=np.int64),
                np.zeros((1, k)), np.empty(1, dtype=np.int64), np.empty((1, k), dtype=np.bool_),
                np.empty((1, k)), np.empty(1, dtype=np.bool_),
            )  # fmt: skip
        sc, prop, r, action, allowed, ttc, fallback = buf
        if scan.shape != (self.lidar.beams,) or not 0 <= proposed < k:
            return int(self.decide(np.atleast_2d(scan), np.array([proposed]), rank).action[0])
        sc[0] = scan
        prop[0] = proposed
        has_rank = rank is not None
        if has_rank:
            r[0] = rank
        _shield_kernel(
            sc, self._cos, self._sin, float(self.lidar.range_max), self._reach,
            self._first, self._t1, self._cont, self._t2, bool(self.can_stay), float(self.never),
            float(self.robot.radius), float(self.config.margin), BERTH_TOL, self._near_s,
            prop, r, has_rank, self._vw, action, allowed, ttc, fallback,
        )  # fmt: skip
        return int(action[0])


@nb.njit(cache=True, nogil=True, inline="always")
def _near2(px, py, ox, oy, m):  # pragma: no cover - compiled
    """Squared distance from (px, py) to the nearest of the first m returns."""
    best = np.inf
    for j in range(m):
        dx = px - ox[j]
        dy = py - oy[j]
        best = min(best, dx * dx + dy * dy)
    return best


@nb.njit(cache=True, nogil=True)
def _fallback_score(a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, m):
    """(time to contact, berth) of action a's path: its step, then its best escape.

    Time to contact: when the disc first touches a return (``never`` if it
    does not within the horizon). Berth: the smallest clearance (m) over the
    step and the first ``near_s`` samples of the escape. The best escape is
    the one with the later contact, then the wider berth.
    """  # pragma: no cover - compiled
    hit2 = radius * radius
    d_step = np.inf
    for s in range(first.shape[1]):
        d = _near2(first[a, s, 0], first[a, s, 1], ox, oy, m)
        d_step = min(d_step, d)
        if d <= hit2:
            return t1[a, s], math.sqrt(d_step) - radius
    if can_stay or cont.shape[1] == 0:
        return never, math.sqrt(d_step) - radius
    best_t, best_d = -1.0, -1.0
    for e in range(cont.shape[1]):
        te, de = never, d_step
        for s in range(cont.shape[2]):
            d = _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, m)
            if s < near_s:
                de = min(de, d)
            if d <= hit2:
                te = t2[e, s]
                break
        if te > best_t or (te == best_t and de > best_d):
            best_t, best_d = te, de
    return best_t, math.sqrt(best_d) - radius


@nb.njit(cache=True, nogil=True)
def _shield_kernel(
    scan, cos, sin, range_max, reach, first, t1, cont, t2, can_stay, never,
    radius, margin, tol, near_s, proposed, rank, has_rank, vw, action, allowed, ttc, fallback,
):  # fmt: skip  # pragma: no cover - compiled
    """Check every action of every robot and pick the one that runs (see :class:`Shield`).

    ``ttc[i, a]``: how long the disc stays more than ``margin`` from every
    return along action a's step and then its best escape (``never`` if the
    whole horizon is clear, i.e. the action is allowed). Escapes are tried in
    order and the first clear one settles the action.
    """
    n, beams = scan.shape
    k, s1, _ = first.shape
    e_n, s2 = cont.shape[1], cont.shape[2]
    safe2 = (radius + margin) ** 2
    ox = np.empty(beams)
    oy = np.empty(beams)
    score = np.empty(k)
    hit = np.empty(k)
    for i in range(n):
        m = 0
        for b in range(beams):  # the returns that can matter
            rr = scan[i, b]
            if np.isfinite(rr) and rr < range_max and rr <= reach:
                ox[m] = rr * cos[b]
                oy[m] = rr * sin[b]
                m += 1
        any_ok = False
        for a in range(k):
            t = never
            for s in range(s1):
                if _near2(first[a, s, 0], first[a, s, 1], ox, oy, m) <= safe2:
                    t = t1[a, s]
                    break
            if t == never and not can_stay:
                t = 0.0
                for e in range(e_n):
                    te = never
                    for s in range(s2):
                        if _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, m) <= safe2:
                            te = t2[e, s]
                            break
                    t = max(t, te)
                    if t == never:
                        break
            ttc[i, a] = t
            allowed[i, a] = t == never
            any_ok = any_ok or t == never
        fallback[i] = not any_ok
        p = proposed[i]
        if allowed[i, p]:
            action[i] = p
            continue
        # the allowed actions; if none, those whose path (step, then best escape) touches
        # a return latest and, among those, keeps the widest berth (within ``tol``)
        tl = 0.0
        if any_ok:
            for a in range(k):
                score[a] = 1.0 if allowed[i, a] else 0.0
        else:
            tl = tol
            t_max = -1.0
            for a in range(k):
                hit[a], score[a] = _fallback_score(
                    a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, m
                )
                t_max = max(t_max, hit[a])
            for a in range(k):
                if hit[a] < t_max:
                    score[a] = -np.inf
        s_best = -np.inf
        for a in range(k):
            s_best = max(s_best, score[a])
        if score[p] >= s_best - tl:
            action[i] = p
            continue
        pick = -1
        for a in range(k):
            if score[a] < s_best - tl:
                continue
            if pick < 0:
                pick = a
            elif has_rank:
                if rank[i, a] > rank[i, pick] or (
                    np.isnan(rank[i, pick]) and not np.isnan(rank[i, a])
                ):
                    pick = a
            else:
                da = (vw[a, 0] - vw[p, 0]) ** 2 + (vw[a, 1] - vw[p, 1]) ** 2
                dp = (vw[pick, 0] - vw[p, 0]) ** 2 + (vw[pick, 1] - vw[p, 1]) ** 2
                if da < dp:
                    pick = a
        action[i] = pick
