"""A safety shield over any discrete-action policy: only the scan and the robot model.

Before an action runs, the shield checks it on the current lidar scan with the
known kinematics (each action (v, w) is held for ``robot.dt``, the exact arc
of :func:`daac.sim.kernels.integrate_arc`, the robot a disc of
``robot.radius``):

* **Safe for ever (tier 1).** Action k is allowed if the disc stays more
  than ``margin`` from every obstacle point (a) along its own step and (b)
  along at least one *escape* from the pose the step ends in: one action of
  the set held for 0 .. ``lead`` seconds (whole steps), then the sharpest left
  or right turn held for ever, a full circle of radius v / w (Table 1: a4 /
  a5, 0.33 m) checked exactly as the ring the disc sweeps. These escapes are
  closed under one step (after the first step of an escape, the rest of it is
  an escape again), so a robot that only runs tier-1 actions in a static
  world, seen as before, has a tier-1 action at every step: the check is
  recursively feasible. If the set has an action with v = 0 (stop, rotate in
  place), staying put is an escape, safe for ever once (a) holds.
* **Clear for a while (tier 2).** Where no action passes tier 1 (a robot
  that cannot stop needs a free circle 1.05 m across somewhere within reach;
  the TurtleBot3 map's pillar field has few), an action is allowed if (a)
  holds and the sharpest left or right turn held for ``horizon`` seconds stays
  ``margin`` clear (the earlier, finite check).
* **Choice.** If the policy's action is allowed it runs unchanged; otherwise
  the best allowed action by the policy's own ranking (``rank`` (N, K),
  higher is better: DAAC's fused Q) or, without a ranking, the allowed
  action nearest to the policy's in (v / v_max, w / w_max). With
  ``nearest`` the nearest comes first and the ranking breaks ties. If no action is
  allowed (tier 0), the actions whose path (the step, then the better
  tier-2 turn) touches a point latest stand in for the allowed ones, and among
  them those keeping the widest berth over the step and the turn's first
  second (``BERTH_WINDOW``), within ``BERTH_TOL`` = 1 mm; then the ranking.
  With recovery actions (:meth:`Shield.recovery`, the table's last actions
  the policy never picks) the kernel ranks those below the policy's own
  (:class:`~daac.safety.recovery.RecoveryRank`).
* **Scan only.** The obstacles are the scan's returns, read as a polyline
  (``polyline``, the default): neighbouring returns closer than
  2 (radius + margin) are joined by a segment (the disc could not pass
  between them), and a nearer return's shadow is closed along the farther
  beam for ``shadow`` metres; returns at or beyond ``range_max`` and
  non-finite ones are "nothing there". Nothing else is read: no map, no
  pose; the only memory is tier 2's plan, the rest of an escape the shield
  itself certified (an action sequence, not a map), and one flag, *held*
  (below). What a 270 degree lidar cannot see (behind the robot) is covered
  only by ``margin``.
* **The hold** (``hold_margin``, session 14). With an action set that can
  stay put, a robot whose last decision allowed nothing stayed put or turned
  in place, so its next scan is a redraw of the same surroundings: waiting
  for one noisy draw to read clear would be selection on noise. While held,
  tier 1 needs ``margin + hold_margin``; it stays held while what runs stays
  put (v = 0), and the first action that moves ends the hold.

The core is one numba kernel over a batch, torch-free. Imports: ``daac.sim`` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daac.errors import DaacInputError, unknown_choice
from daac.runtime.inputs import finite_number, real_number
from daac.safety.kernels import shield_kernel, unit_velocities
from daac.safety.recovery import RecoveryRank
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import integrate_arc

# Chosen on validation episodes by benchmarks/shield_validate.py with the rule
# declared in docs/shield.md (before the runs); never on the benchmark suites.
SHIELD_MARGIN: float = 0.02  # metres
SHIELD_LEAD: float = 8.0  # seconds: the longest first leg of a tier-1 escape (whole steps)
SHIELD_KEEP: float = 0.0  # metres: tier 2 follows the last tier-1 escape while it stays this clear
# seconds the tier-2 turn is held: a quarter circle of Table 1's sharpest turn (0.3 rad/s),
# the least that turns a robot heading into a wall parallel to it (docs/shield.md)
SHIELD_HORIZON: float = math.pi / 2 / 0.3
SAMPLE_SPACING: float = 0.02  # metres between checked disc centres along a path
# the scan as a polyline (session 3; chosen by the rule declared in docs/shield.md)
SHIELD_POLYLINE: bool = True
# metres a closed shadow edge reaches beyond the nearer return (inf: out to the farther one);
# chosen by the rule declared in docs/shield.md on validation (grid 0.25, 0.5, 1, 2, inf: its edge)
SHIELD_SHADOW: float = 0.25
# session 4: which ranking orders the allowed actions at an override, and whether the
# allowed action nearest the policy's pick comes first (docs/shield.md, "Session 4")
SHIELD_RANK: str = "fused"
SHIELD_NEAREST: bool = False
RANKS: tuple[str, ...] = ("fused", "goal")
# session 14 (docs/shield.md, "Session 14"): the extra clearance a *held* robot's tier-1
# check needs (its last decision allowed nothing, so it stayed put or turned in place and
# this scan is a redraw from the same place). HOLD_MARGIN is the value the rule declared
# from the lidar's noise (one standard deviation); SHIELD_HOLD_MARGIN the default.
HOLD_MARGIN: float = LidarConfig().noise_std  # the simulator's (LIDAR_NOISE_STD)
SHIELD_HOLD_MARGIN: float = 0.0
BERTH_TOL: float = 0.001  # metres: berths this close are equal (the ranking decides)
BERTH_WINDOW: float = 1.0  # seconds of the tier-2 turn the fallback's berth looks at
PLAN_COLS: int = 5  # a robot's plan: the escape left (p, j, e and its action), held or not


@dataclass(frozen=True)
class ShieldConfig:
    """What the shield checks.

    Attributes:
        margin: metres; an action is allowed only if the disc keeps more than
            this from every obstacle point along its step and an escape.
        lead: seconds: the longest first leg of a tier-1 escape (one action
            held for whole steps, ``round(lead / dt)`` of them at most) before
            the sharpest turn's full circle.
        keep: metres: where no action is safe for ever, the rest of the escape
            that certified the last action (tier 2) runs while the disc keeps
            more than this from every point along it.
        horizon: seconds the sharpest turn is held in the tier-3 check.
        sample_spacing: metres between the checked disc centres along a path
            (at most this far apart; the sim's 0.2 s step is 8 cm at 0.4 m/s).
        polyline: read the scan as a polyline, not as points: neighbouring
            returns closer than the robot's width plus two margins (it could
            not pass between them) are one surface, and the shadow behind a
            nearer return is closed along the farther beam (docs/shield.md,
            session 3: what the 108 beams miss between them).
        shadow: metres a closed shadow edge reaches beyond the nearer return
            (polyline; inf: out to the farther return or ``range_max``, at most).
        rank: which of the policy's rankings orders the allowed actions when
            its pick is forbidden: ``"fused"`` (its own: ``rank()`` or
            ``last["q"]``, DAAC's fused Q of eq. 14) or ``"goal"`` (``last["q_g"]``,
            the Goal network's Q; a policy without one keeps its own ranking).
        nearest: the allowed action nearest the policy's pick in
            (v / v_max, w / w_max) runs, the ranking only breaking ties.
        hold_margin: metres; with an action set that can stay put, a robot whose
            last decision allowed no action (tier 0) is held: its tier-1 check
            needs ``margin + hold_margin`` until an action that moves runs (0:
            off). One flag per robot in the plan (column 4), cleared with it.
    """

    margin: float = SHIELD_MARGIN
    lead: float = SHIELD_LEAD
    keep: float = SHIELD_KEEP
    horizon: float = SHIELD_HORIZON
    sample_spacing: float = SAMPLE_SPACING
    polyline: bool = SHIELD_POLYLINE
    shadow: float = SHIELD_SHADOW
    rank: str = SHIELD_RANK
    nearest: bool = SHIELD_NEAREST
    hold_margin: float = SHIELD_HOLD_MARGIN

    def __post_init__(self) -> None:
        """One DaacInputError naming the field: a number out of range, text or a bool
        where a number goes (a TypeError from a comparison, or True read as 1 m), a
        flag that is not a bool ("no" turned the polyline on), an unknown rank."""
        numbers = (
            ("margin", self.margin, 0.0, None, None, ">= 0 m"),
            ("lead", self.lead, 0.0, None, 60.0, "in [0, 60] s"),
            ("keep", self.keep, 0.0, None, self.margin, f"in [0, margin = {self.margin}] m"),
            ("horizon", self.horizon, 0.0, None, None, ">= 0 s"),
            ("hold_margin", self.hold_margin, 0.0, None, None, ">= 0 m"),
            ("sample_spacing", self.sample_spacing, None, 0.0, None, "> 0 m"),
        )
        for name, value, lo, lo_open, hi, expected in numbers:
            if not finite_number(value, lo=lo, lo_open=lo_open, hi=hi):
                raise DaacInputError(f"got {value!r}", field=f"shield.{name}", expected=expected)
        if not (real_number(self.shadow) and self.shadow > 0):  # inf: no limit
            raise DaacInputError(
                f"got {self.shadow!r}", field="shield.shadow", expected="> 0 m (inf: no limit)"
            )
        for name, flag in (("polyline", self.polyline), ("nearest", self.nearest)):
            if not isinstance(flag, bool | np.bool_):
                raise DaacInputError(f"got {flag!r}", field=f"shield.{name}", expected="a bool")
        if self.rank not in RANKS:
            raise unknown_choice("rank", str(self.rank), RANKS, field="shield.rank")


@dataclass
class ShieldDecision:
    """One batch of shielded decisions.

    Attributes:
        action: the action that runs (N,) int64.
        override: True where it differs from the policy's (N,).
        allowed: which actions passed the check of the robot's tier (N, K).
        tier: (N,) 1 = some action is safe for ever, 2 = none is but some is
            clear for the horizon, 0 = none is allowed (the fallback ran).
        berth: (N, K) metres, tier 1: the smallest clearance of the disc along
            the action's step and its best escape; a bound (cut short) below
            ``margin`` or once an escape beats it.
        fallback: True where no action was allowed (N,).
    """

    action: np.ndarray
    override: np.ndarray
    allowed: np.ndarray
    tier: np.ndarray
    berth: np.ndarray
    fallback: np.ndarray


def _path(v: float, w: float, duration: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Poses (S, 3) and times (S,) along (v, w) held from the origin, at most ``spacing`` apart."""
    length = abs(v) * duration
    s = max(1, math.ceil(length / spacing - 1e-9))
    times = duration * np.arange(1, s + 1) / s
    poses = np.array([integrate_arc(0.0, 0.0, 0.0, v, w, float(t)) for t in times])
    return poses, times


def _compose(base: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Poses ``local`` (..., 3) given in the frame of pose ``base`` (3,), in the outer frame."""
    c, s = math.cos(base[2]), math.sin(base[2])
    out = np.empty_like(local)
    out[..., 0] = base[0] + c * local[..., 0] - s * local[..., 1]
    out[..., 1] = base[1] + s * local[..., 0] + c * local[..., 1]
    out[..., 2] = base[2] + local[..., 2]
    return out


def escape_actions(actions: np.ndarray) -> tuple[list[int], bool]:
    """The circling escapes (sharpest left, sharpest right turn) and whether stopping is one.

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
        self.prefix_steps = j_max = int(round(cfg.lead / dt))

        # the step of every action, samples padded by repeating the end pose
        firsts = [_path(v, w, dt, cfg.sample_spacing)[0] for v, w in acts]
        s1 = max(len(p) for p in firsts)
        first = np.stack([np.concatenate([p, np.repeat(p[-1:], s1 - len(p), 0)]) for p in firsts])
        end = first[:, -1, :]  # (K, 3) pose after one step
        # escapes' first legs: action p held j_max steps from each step's end, sampled per step
        per = [max(1, math.ceil(abs(v) * dt / cfg.sample_spacing - 1e-9)) for v, _ in acts]
        sp = max(1, j_max * max(per))
        pre = np.zeros((k, k, sp, 2))
        pre_j = np.zeros((k, sp), dtype=np.int64)  # > 0: this sample ends whole step j
        pre_n = np.zeros(k, dtype=np.int64)
        legs = np.zeros((k, j_max + 1, 3))  # pose after j steps of p, from the origin
        for p, (v, w) in enumerate(acts):
            n = j_max * per[p]
            pre_n[p] = n
            times = dt * np.arange(1, n + 1) / per[p]
            local = np.array([integrate_arc(0.0, 0.0, 0.0, v, w, float(t)) for t in times])
            if n:
                pre[:, p, :n] = np.stack([_compose(end[a], local)[:, :2] for a in range(k)])
                pre_j[p, per[p] - 1 : n : per[p]] = np.arange(1, j_max + 1)
            legs[p] = [integrate_arc(0.0, 0.0, 0.0, v, w, dt * j) for j in range(j_max + 1)]
        # centres of the escape circles after the step and j steps of p: (K, K, J + 1, E, 2)
        ring_r = np.array([abs(acts[e, 0] / acts[e, 1]) for e in esc])
        cen = np.zeros((k, k, j_max + 1, max(1, len(esc)), 2))
        for a in range(k):
            poses = _compose(end[a], legs)  # (K, J + 1, 3)
            for i, e in enumerate(esc):
                r_signed = acts[e, 0] / acts[e, 1]  # > 0 turns left
                cen[a, :, :, i, 0] = poses[..., 0] - r_signed * np.sin(poses[..., 2])
                cen[a, :, :, i, 1] = poses[..., 1] + r_signed * np.cos(poses[..., 2])
        # tier 2: the sharpest turns held for ``horizon`` from each step's end, sampled
        t1 = np.zeros((k, s1))
        for i, (v, w) in enumerate(acts):
            t = _path(v, w, dt, cfg.sample_spacing)[1]
            t1[i] = np.concatenate([t, np.repeat(t[-1:], s1 - len(t))])
        conts = [
            _path(float(acts[e, 0]), float(acts[e, 1]), cfg.horizon, cfg.sample_spacing)
            for e in esc
        ]
        s2 = max((len(t) for _, t in conts), default=1)
        cont = np.zeros((k, len(esc), s2, 2))
        t2 = np.zeros((len(esc), s2))
        for j, (pp, t) in enumerate(conts):
            pp = np.concatenate([pp, np.repeat(pp[-1:], s2 - len(pp), axis=0)])
            for a in range(k):
                cont[a, j] = _compose(end[a], pp)[:, :2]
            t2[j] = dt + np.concatenate([t, np.repeat(t[-1:], s2 - len(t))])
        self._cont, self._t1, self._t2 = np.ascontiguousarray(cont), t1, t2
        self._near_s = int(np.sum(t2[0] <= dt + BERTH_WINDOW)) if len(esc) else 0
        self.never = math.inf if self.can_stay else dt + cfg.horizon
        self._first = np.ascontiguousarray(first[..., :2])
        self._pre, self._pre_j, self._pre_n = np.ascontiguousarray(pre), pre_j, pre_n
        self._cen, self._ring_r = np.ascontiguousarray(cen), np.ascontiguousarray(ring_r)
        # beyond this range no point can come within radius + margin of any checked path
        far = [np.hypot(first[..., 0], first[..., 1]).max()]
        far.append(float(np.hypot(pre[..., 0], pre[..., 1]).max()))
        far.append(float(np.hypot(cont[..., 0], cont[..., 1]).max(initial=0.0)))
        if len(esc):
            far.append(float((np.hypot(cen[..., 0], cen[..., 1]) + ring_r.max()).max()))
        self._reach = float(max(far)) + robot.radius + cfg.margin
        # two returns closer than this: the disc could not pass between them (polyline)
        self.link = 2.0 * (float(robot.radius) + cfg.margin) if cfg.polyline else 0.0
        self._cos = np.cos(lidar.angles)
        self._sin = np.sin(lidar.angles)
        self._vw = unit_velocities(acts)
        # no recovery actions: the kernel's recovery arguments (turn, spin, stop, held)
        self._no_rec = (np.zeros(k), np.zeros(k), np.zeros(k, dtype=np.bool_), np.zeros(0))
        self._esc_act = np.array(esc if esc else [0], dtype=np.int64)
        self._one: tuple[np.ndarray, ...] | None = None  # decide_one's buffers

    @property
    def reach(self) -> float:
        """Metres: obstacle points farther from the robot than this cannot matter."""
        return self._reach

    def recovery(self, n_policy: int) -> RecoveryRank:
        """The recovery ranking where the policy ranks only the first ``n_policy`` actions."""
        return RecoveryRank(self.actions, n_policy)

    def decide(
        self,
        scan: np.ndarray,
        proposed: np.ndarray,
        rank: np.ndarray | None = None,
        plan: np.ndarray | None = None,
    ) -> ShieldDecision:
        """Shield the policy's ``proposed`` actions (N,) given scans (N, beams) in metres.

        ``plan``: (N, 5) int64, each robot's
        escape left from its last decision (columns 0-3, ``[-1, 0, 0, 0]``: none)
        and whether it is held (column 4, ``ShieldConfig.hold_margin``), read and
        updated in place; :meth:`new_plan` makes one. Without it every decision
        starts with no plan (tier 2 never runs) and unheld.
        """
        return self.decide_with_recovery(scan, proposed, rank, plan, None)

    def decide_with_recovery(
        self,
        scan: np.ndarray,
        proposed: np.ndarray,
        rank: np.ndarray | None,
        plan: np.ndarray | None,
        recovery: RecoveryRank | None,
    ) -> ShieldDecision:
        """:meth:`decide`; with ``recovery`` (:meth:`recovery`), the policy's ranking
        ``rank`` is (N, ``recovery.kp``) and ``recovery.held`` is read and updated."""
        scan = np.ascontiguousarray(scan, dtype=np.float64)
        if scan.ndim != 2 or scan.shape[1] != self.lidar.beams:
            raise DaacInputError(
                f"got shape {scan.shape}", field="scan", expected=f"(N, {self.lidar.beams})"
            )
        n, k = scan.shape[0], len(self.actions)
        prop = np.asarray(proposed, dtype=np.int64).reshape(-1)
        if prop.shape != (n,) or (n and (prop.min() < 0 or prop.max() >= k)):
            raise ValueError(f"proposed must be ({n},) actions in [0, {k})")
        kp = k if recovery is None else self._check(recovery)
        has_rank = rank is not None
        r = (
            np.ascontiguousarray(rank, dtype=np.float64)
            if has_rank
            else np.zeros((n, kp), dtype=np.float64)
        )
        if r.shape != (n, kp):
            raise ValueError(f"rank must be ({n}, {kp}), got {r.shape}")
        action = np.empty(n, dtype=np.int64)
        allowed = np.empty((n, k), dtype=np.bool_)
        berth = np.empty((n, k))
        tier = np.empty(n, dtype=np.int64)
        if plan is None:
            plan = self.new_plan(n)
        elif plan.shape != (n, PLAN_COLS) or plan.dtype != np.int64 or not plan.flags.c_contiguous:
            raise ValueError(
                f"plan must be a C-contiguous ({n}, {PLAN_COLS}) int64 array (Shield.new_plan)"
            )
        self._run(scan, prop, r, has_rank, plan, recovery, (action, allowed, berth, tier))
        return ShieldDecision(action, action != prop, allowed, tier, berth, tier == 0)

    @staticmethod
    def new_plan(n: int) -> np.ndarray:
        """Plans (N, 5) for N robots that have none yet (a new episode): no escape, not held."""
        plan = np.zeros((n, PLAN_COLS), dtype=np.int64)
        plan[:, 0] = -1
        return plan

    @staticmethod
    def plan_for(plan: np.ndarray, n: int) -> np.ndarray:
        """``plan`` itself if it holds N robots' plans, else N new ones.

        The one place the tier-2 plans follow a change of batch size: a caller
        that drives N robots without announcing them (no ``reset(N)``) starts
        them with no plan; robots whose row is kept keep theirs.
        """
        return plan if len(plan) == n else Shield.new_plan(n)

    def _check(self, recovery: RecoveryRank) -> int:
        """The policy's share of the table (recovery.kp), if ``recovery`` is for this table."""
        if recovery.k != len(self.actions) or not 0 < recovery.kp < recovery.k:
            raise ValueError(
                f"recovery ranks {recovery.k} actions, the shield has {len(self.actions)}"
                " (Shield.recovery makes one)"
            )
        return recovery.kp

    def _run(
        self,
        scan: np.ndarray,
        prop: np.ndarray,
        r: np.ndarray,
        has_rank: bool,
        plan: np.ndarray,
        recovery: RecoveryRank | None,
        out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        action, allowed, berth, tier = out
        if recovery is None:
            kp, (turn, spin, stop, held) = len(self.actions), self._no_rec
        else:
            kp, turn, spin, stop = recovery.kp, recovery.turn, recovery.spin, recovery.stop
            held = recovery.held_for(len(prop))
        shield_kernel(
            scan, self._cos, self._sin, float(self.lidar.range_max), self._reach, self.link,
            float(self.config.shadow),
            self._first, self._pre, self._pre_j, self._pre_n, self._cen, self._ring_r,
            self._t1, self._cont, self._t2, float(self.never), self._near_s,
            bool(self.can_stay), float(self.robot.radius), float(self.config.margin),
            float(self.config.keep), float(self.config.hold_margin), BERTH_TOL, self._esc_act,
            plan, prop, r, has_rank, bool(self.config.nearest), self._vw, kp, turn, spin, stop,
            held, action, allowed, berth, tier,
        )  # fmt: skip

    def decide_one(
        self,
        scan: np.ndarray,
        proposed: int,
        rank: np.ndarray | None = None,
        recovery: RecoveryRank | None = None,
    ) -> int:
        """The action that runs for one robot: :meth:`decide` at batch 1 without its overhead.

        ``scan`` (beams,) float64 metres, ``rank`` (K,) or None; with ``recovery``
        (:meth:`decide_with_recovery`, one robot's held turn) ``rank`` is
        (``recovery.kp``,). The same kernel and result as :meth:`decide`;
        the buffers are the shield's own, so one thread per Shield, and so is
        the one robot's plan (tier 2): :meth:`reset_one` at a new episode.
        """
        k = len(self.actions)
        kp = k if recovery is None else self._check(recovery)
        buf = self._one
        if buf is None or buf[2].shape[1] != kp:
            plan1 = self.new_plan(1) if buf is None else buf[-1]
            buf = self._one = (
                np.empty((1, self.lidar.beams)), np.zeros(1, dtype=np.int64),
                np.zeros((1, kp)), np.empty(1, dtype=np.int64), np.empty((1, k), dtype=np.bool_),
                np.empty((1, k)), np.empty(1, dtype=np.int64), plan1,
            )  # fmt: skip
        sc, prop, r, action, allowed, berth, tier, plan = buf
        if scan.shape != (self.lidar.beams,) or not 0 <= proposed < k:
            rk = None if rank is None else np.atleast_2d(rank)
            d = self.decide_with_recovery(
                np.atleast_2d(scan), np.array([proposed]), rk, plan, recovery
            )
            return int(d.action[0])
        sc[0] = scan
        prop[0] = proposed
        has_rank = rank is not None
        if has_rank:
            r[0] = rank
        self._run(sc, prop, r, has_rank, plan, recovery, (action, allowed, berth, tier))
        return int(action[0])

    def reset_one(self) -> None:
        """Forget :meth:`decide_one`'s plan and hold (a new episode, the robot moved by hand)."""
        if self._one is not None:
            self._one[-1][:] = self.new_plan(1)
