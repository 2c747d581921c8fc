"""Any Policy behind the shield: the policy proposes, the shield lets the action run or replaces it.

Duck-typed over the Policy contract of :mod:`daac.eval.policy` (no import of it,
so this stays torch-free and below ``eval`` in the layers).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daac.runtime.inputs import episode_mask, observation_fields, robot_count
from daac.safety.recovery import RecoveryRank, check_extends
from daac.safety.shield import Shield, ShieldConfig
from daac.sim.config import LidarConfig, RobotConfig


def policy_rank(policy: Any, n: int, k: int, which: str = "fused") -> np.ndarray | None:
    """The policy's ranking of the K actions (N, K), higher is better, or None.

    ``which="goal"`` (``ShieldConfig.rank``): ``policy.last["q_g"]`` (DAAC / QD:
    the Goal network's Q) if shaped (N, K). Otherwise, or without it, the
    policy's own: ``policy.rank()`` if it has one, else ``policy.last["q"]``
    (DAAC / QD: the fused Q of eq. 14; e2e: its Q), if shaped (N, K). None
    means the shield falls back to the allowed action nearest the proposed
    one (:class:`~daac.safety.shield.Shield`).
    """
    if which == "goal":
        q_g = (getattr(policy, "last", None) or {}).get("q_g")
        if q_g is not None and np.shape(q_g) == (n, k):
            return np.asarray(q_g, dtype=np.float64)
    fn = getattr(policy, "rank", None)
    q = fn() if callable(fn) else (getattr(policy, "last", None) or {}).get("q")
    if q is None:
        return None
    q = np.asarray(q, dtype=np.float64)
    return q if q.shape == (n, k) else None


def _pairs(table: Any) -> tuple[tuple[float, float], ...]:
    return tuple((float(v), float(w)) for v, w in np.asarray(table, dtype=np.float64))


class ShieldedPolicy:
    """``inner`` with every action checked by a :class:`Shield` before it runs.

    ``last`` holds the inner policy's explanation plus, per robot (N,):
    ``proposed`` (the inner policy's action, or the in-place turn it asked for),
    ``override`` (the shield replaced it), ``shield_fallback`` (no action was allowed) and
    ``shield_tier`` (1 safe for ever, 2 the certified escape, 3 clear for the
    horizon, 0 fallback). Traces keep them; ``EpisodeResult.overrides``
    counts the overridden steps. ``plan`` (N, 5) is each robot's certified
    escape (tier 2) and hold flag, cleared at ``reset`` and ``episode_start``. After every
    decision the inner policy is told the actions that ran (``executed``, if
    it has one), so a memory of the robot's motion (``hold_turn``) follows
    the shield's override.

    **Recovery actions**: ``robot``'s action table may extend the inner
    policy's (``inner.actions`` first, in order; e.g. ``spin-stop`` behind a
    Table 1 policy). The extra actions are the shield's only: the policy never
    proposes them, they rank below every policy action, in-place turns first
    in a held direction, stop last (:class:`~daac.safety.recovery.RecoveryRank`),
    and ``actions`` (what the robot drives with) is the whole table. The one exception:
    an inner policy may ask for an in-place turn (``last["spin_request"]``, the
    planner's rotation shim, ``PlannerConfig.rotate_to_path``), which is then its
    proposal, checked like any other. An index
    outside the inner table reaches the inner ``executed`` as it is. A table that
    does not start with the inner policy's is one error naming ``field``.
    """

    def __init__(
        self,
        inner: Any,
        robot: RobotConfig | None = None,
        lidar: LidarConfig | None = None,
        config: ShieldConfig | None = None,
        field: str = "shield actions",
    ) -> None:
        self.inner = inner
        acts = getattr(inner, "actions", None)
        if robot is None:  # the robot the inner policy drives
            robot = RobotConfig() if acts is None else RobotConfig(actions=_pairs(acts))
        self.shield = Shield(robot, lidar or LidarConfig(), config)
        self.actions = robot.actions
        own = len(acts) if acts is not None else len(robot.actions)
        if acts is not None:  # the robot's table is the policy's, or extends it
            check_extends(np.asarray(acts, dtype=np.float64), robot.action_array, field)
        self.recovery: RecoveryRank | None = None  # the shield's own extra actions, if any
        if len(robot.actions) != own:
            self.recovery = self.shield.recovery(own)
        self.n_policy = own  # the inner policy's actions: the first n_policy of the robot's
        self.name = f"{getattr(inner, 'name', type(inner).__name__)}+shield"
        self.last: dict[str, np.ndarray] = {}
        self.plan = self.shield.new_plan(0)  # each robot's escape left (Shield.decide's plan)

    @property
    def needs_map(self) -> bool:
        """What the wrapped policy says: a ``+planner`` inside runs on map suites only."""
        return bool(getattr(self.inner, "needs_map", False))

    @property
    def params(self) -> dict[str, float]:
        """The inner policy's constants plus the shield's (margin, lead, ..., rank, nearest)."""
        out = dict(getattr(self.inner, "params", {}) or {})
        cfg = self.shield.config
        out["shield_margin"] = float(cfg.margin)
        out["shield_lead"] = float(cfg.lead)
        out["shield_keep"] = float(cfg.keep)
        out["shield_horizon"] = float(cfg.horizon)
        out["shield_polyline"] = float(cfg.polyline)  # 1: the scan read as a polyline
        out["shield_shadow"] = float(cfg.shadow)
        out["shield_rank_goal"] = float(cfg.rank == "goal")  # 1: allowed actions ranked by Q_g
        out["shield_nearest"] = float(cfg.nearest)  # 1: the allowed action nearest the pick first
        out["shield_hold_margin"] = float(cfg.hold_margin)  # m: a held robot's extra clearance
        out["shield_recovery"] = float(len(self.actions) - self.n_policy)  # extra actions
        return out

    def reset(self, num: int) -> None:
        num = robot_count(num)
        self.inner.reset(num)
        self.last = {}
        self.plan = self.shield.new_plan(num)
        if self.recovery is not None:
            self.recovery.reset(num)

    def episode_start(self, mask: np.ndarray) -> None:
        mask = episode_mask(mask)
        self.plan = self.shield.plan_for(self.plan, len(mask))
        self.plan[mask] = self.shield.new_plan(int(mask.sum()))
        if self.recovery is not None:
            self.recovery.forget(mask)
        fn = getattr(self.inner, "episode_start", None)
        if fn is not None:
            fn(mask)

    def begin_episodes(self, slots: np.ndarray, episodes: list[Any]) -> None:
        """Passed on to a map-aware inner policy (the planner); the shield ignores it."""
        fn = getattr(self.inner, "begin_episodes", None)
        if fn is not None:
            fn(slots, episodes)

    def executed(self, actions: np.ndarray) -> None:
        """Tell the inner policy which actions ran (the policy contract's ``executed``)."""
        fn = getattr(self.inner, "executed", None)
        if fn is not None:
            fn(actions)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        proposed = self._requested(np.asarray(self.inner.act(obs)).astype(np.int64))
        (scan,) = observation_fields(obs, ("scan",))  # the only thing the shield reads
        scan = np.asarray(scan)
        if scan.ndim == 1 and len(proposed) == 1:  # one robot's scan (beams,), as the
            scan = scan[None]  # composed policies take it (NavigationEnv's observation)
        n = len(proposed)
        self.plan = self.shield.plan_for(self.plan, n)  # driven without reset: no plans yet
        rank = policy_rank(self.inner, n, self.n_policy, self.shield.config.rank)
        d = self.shield.decide_with_recovery(scan, proposed, rank, self.plan, self.recovery)
        self.executed(d.action)
        self.last = {
            **(getattr(self.inner, "last", None) or {}),
            "proposed": proposed,
            "override": d.override,
            "shield_fallback": d.fallback,
            "shield_tier": d.tier,
        }
        return d.action

    def _requested(self, proposed: np.ndarray) -> np.ndarray:
        """The inner policy's pick, or the in-place turn it asks for instead
        (``last["spin_request"]`` (N,): +1 left, -1 right, 0 none; the planner's rotation
        shim), where the shield has recovery turns: the request is then the proposal the
        shield checks. Without recovery turns the request is ignored."""
        request = (getattr(self.inner, "last", None) or {}).get("spin_request")
        if request is None or self.recovery is None or np.shape(request) != proposed.shape:
            return proposed
        return self.recovery.requested(proposed, np.asarray(request))
