"""Recovery actions: what the shield may run beyond the policy's own action table.

A Table 1 policy (the paper's five forward actions) on a base that can also
stop and rotate in place (``spin-stop``): the policy ranks its five actions,
and only the shield may run the others, where none of the policy's is allowed
(docs/shield.md, "Session 5"). :class:`RecoveryRank` extends the policy's
ranking to the robot's whole table so the shield's kernel can order them:

* every policy action above every recovery action (the policy's order kept);
* among the recovery actions, the in-place turn in the *held* direction first,
  then the other in-place turns, then any other extra action, stop last. The
  held direction is the one the last recovery turn ran, kept until one of the
  policy's actions runs again (as ROS's rotate recovery keeps turning until
  the planner finds a path); a new recovery turns to the side of the policy's
  best-ranked turning action.

Imports: numpy only (a robot's computer runs it beside the runtime).
"""

from __future__ import annotations

import numpy as np

from daac.errors import DaacInputError


def check_extends(policy_actions: np.ndarray, robot_actions: np.ndarray, field: str) -> None:
    """The robot's table must start with the policy's (same (v, w), same order).

    Raises:
        DaacInputError: naming both tables.
    """
    p = np.asarray(policy_actions, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(robot_actions, dtype=np.float64).reshape(-1, 2)
    if len(r) < len(p) or not np.allclose(r[: len(p)], p, atol=1e-9, rtol=0.0):
        raise DaacInputError(
            f"the shield's actions {r.tolist()} do not extend the policy's {p.tolist()}",
            field=field,
            expected="an action set whose first actions are the policy's, in order"
            " (e.g. spin-stop for a Table 1 policy)",
        )


class RecoveryRank:
    """The policy's ranking (N, Kp) extended to the robot's K >= Kp actions, per robot.

    ``rank`` builds the (N, K) ranking the shield reads; ``ran`` is told the
    actions that ran (it keeps each robot's held turn direction); ``forget``
    clears it for robots that start anew.
    """

    def __init__(self, robot_actions: np.ndarray, n_policy: int) -> None:
        acts = np.asarray(robot_actions, dtype=np.float64).reshape(-1, 2)
        if not 0 < n_policy < len(acts):
            raise ValueError(f"need 0 < n_policy < {len(acts)}, got {n_policy}")
        self.k, self.kp = len(acts), n_policy
        v, w = acts[:, 0], acts[:, 1]
        extra = np.arange(self.k) >= n_policy
        self._spin = np.where(extra & (v == 0.0), np.sign(w), 0.0)  # +1 left, -1 right
        self._stop = extra & (v == 0.0) & (w == 0.0)
        self._turn_w = w[:n_policy]  # the policy's turning actions: their side
        vmax = max(float(np.abs(v).max()), 1e-9)
        wmax = max(float(np.abs(w).max()), 1e-9)
        self._vw = acts / np.array([vmax, wmax])
        self.held = np.zeros(0)  # (N,) the recovery turn's direction, 0 = none

    def reset(self, n: int) -> None:
        self.held = np.zeros(n)

    def forget(self, mask: np.ndarray) -> None:
        """Robots where ``mask`` is True start with no held direction."""
        mask = np.asarray(mask, dtype=bool)
        if self.held.shape != mask.shape:
            self.held = np.zeros(len(mask))
        self.held[mask] = 0.0

    def rank(self, policy_rank: np.ndarray | None, proposed: np.ndarray) -> np.ndarray:
        """The (N, K) ranking: the policy's, then the recovery actions' order.

        ``policy_rank`` (N, Kp), higher is better, or None: then the policy's
        actions rank by nearness to its pick in (v / v_max, w / w_max), the
        shield's own rule for a policy without a ranking.
        """
        prop = np.asarray(proposed, dtype=np.int64).reshape(-1)
        n = len(prop)
        if self.held.shape != (n,):
            self.held = np.zeros(n)
        if policy_rank is None:
            d = self._vw[None, : self.kp, :] - self._vw[prop][:, None, :]
            q = -np.hypot(d[..., 0], d[..., 1])
        else:
            q = np.asarray(policy_rank, dtype=np.float64).reshape(n, self.kp)
        left = np.where(self._turn_w > 0, q, -np.inf).max(axis=1, initial=-np.inf)
        right = np.where(self._turn_w < 0, q, -np.inf).max(axis=1, initial=-np.inf)
        side = np.where(self.held != 0, self.held, np.where(left >= right, 1.0, -1.0))
        # recovery order: held turn 3, other turns 2, other extras 1, stop 0 (below all of q)
        order = np.where(self._spin[None, :] == 0.0, 1.0, 2.0) + (
            self._spin[None, :] * side[:, None] > 0
        )
        order = np.where(self._stop[None, :], 0.0, order)
        low = np.where(np.isfinite(q), q, np.inf).min(axis=1)  # the worst finite policy rank
        floor = np.where(np.isfinite(low), low, 0.0) - 10.0
        out = np.empty((n, self.k))
        out[:, : self.kp] = q
        out[:, self.kp :] = floor[:, None] - 4.0 + order[:, self.kp :]
        return out

    def ran(self, actions: np.ndarray) -> None:
        """The actions (N,) that ran: a recovery turn sets the held direction, a policy
        action clears it (stop and other extras keep it)."""
        a = np.asarray(actions, dtype=np.int64).reshape(-1)
        if self.held.shape != a.shape:
            self.held = np.zeros(len(a))
        spin = self._spin[a]
        self.held = np.where(a < self.kp, 0.0, np.where(spin != 0.0, spin, self.held))
