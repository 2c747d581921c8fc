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

The order itself is computed in the shield's kernel
(:func:`daac.safety.kernels.recovery_row`), only where the policy's pick is
forbidden; a :class:`RecoveryRank` holds what it reads: the table's recovery
kinds and each robot's held turn (``Shield.decide_with_recovery``,
``Shield.decide_one``). Imports: numpy and the shield's kernels (numba).
"""

from __future__ import annotations

import numpy as np

from daac.errors import DaacInputError
from daac.safety.kernels import recovery_ran, recovery_ranks, unit_velocities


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
    """What the shield's kernel needs to rank the robot's K >= Kp actions, per robot.

    The first ``kp`` actions are the policy's; ``turn`` (K,) is the side of each of
    them (+1 left, -1 right, 0 straight; 0 for the extra actions), ``spin`` (K,) that
    of each extra in-place turn (v = 0), ``stop`` (K,) marks the extra stop. ``held``
    (N,) is each robot's held turn direction (0 = none): the kernel reads it and
    updates it after every decision; ``reset`` / ``forget`` clear it for robots that
    start anew. ``rank`` and ``ran`` run the kernel's own functions outside a
    decision (the ranking a decision would use; the held turn after given actions).
    """

    def __init__(self, robot_actions: np.ndarray, n_policy: int) -> None:
        acts = np.asarray(robot_actions, dtype=np.float64).reshape(-1, 2)
        if not 0 < n_policy < len(acts):
            raise ValueError(f"need 0 < n_policy < {len(acts)}, got {n_policy}")
        self.k, self.kp = len(acts), n_policy
        v, w = acts[:, 0], acts[:, 1]
        extra = np.arange(self.k) >= n_policy
        self.spin = np.where(extra & (v == 0.0), np.sign(w), 0.0)  # +1 left, -1 right
        self.stop = extra & (v == 0.0) & (w == 0.0)
        self.turn = np.where(extra, 0.0, np.sign(w))  # the policy's turning actions: their side
        self.vw = unit_velocities(acts)  # the shield's measure of nearness (rank's own use)
        self.held = np.zeros(0)  # (N,) the recovery turn's direction, 0 = none

    def reset(self, n: int) -> None:
        self.held = np.zeros(n)

    def forget(self, mask: np.ndarray) -> None:
        """Robots where ``mask`` is True start with no held direction."""
        mask = np.asarray(mask, dtype=bool)
        if self.held.shape != mask.shape:
            self.held = np.zeros(len(mask))
        self.held[mask] = 0.0

    def held_for(self, n: int) -> np.ndarray:
        """``held`` for N robots: itself, or N robots with none if the batch size changed."""
        held = self.held
        if held.shape != (n,):
            self.held = np.zeros(n)
        elif held.dtype != np.float64 or not held.flags.c_contiguous:  # set by hand
            self.held = np.ascontiguousarray(held, dtype=np.float64)
        return self.held

    def rank(self, policy_rank: np.ndarray | None, proposed: np.ndarray) -> np.ndarray:
        """The (N, K) ranking the kernel would use: the policy's, then the recovery order.

        ``policy_rank`` (N, Kp), higher is better, or None: then the policy's actions
        rank by nearness to its pick in (v / v_max, w / w_max), the shield's own rule
        for a policy without a ranking (as minus the squared distance).
        """
        prop = np.ascontiguousarray(proposed, dtype=np.int64).reshape(-1)
        n = len(prop)
        if n and (prop.min() < 0 or prop.max() >= self.k):
            raise ValueError(f"proposed must be actions in [0, {self.k})")
        has_q = policy_rank is not None
        q = (
            np.ascontiguousarray(policy_rank, dtype=np.float64).reshape(n, self.kp)
            if has_q
            else np.zeros((n, self.kp))
        )
        out = np.empty((n, self.k))
        recovery_ranks(
            q, has_q, prop, self.kp, self.vw, self.turn, self.spin, self.stop,
            self.held_for(n), out,
        )  # fmt: skip
        return out

    def requested(self, proposed: np.ndarray, request: np.ndarray) -> np.ndarray:
        """``proposed`` (N,) with each robot's in-place turn request (N,: +1 left, -1
        right, 0 none) put in its place: the first extra in-place turn to that side, where
        the table has one (else the policy's pick stays)."""
        out = np.array(proposed, dtype=np.int64, copy=True).reshape(-1)
        side = np.sign(np.asarray(request, dtype=np.float64).reshape(-1))
        if side.shape != out.shape:
            raise ValueError(f"request must be ({len(out)},), got {side.shape}")
        for s in (1.0, -1.0):
            turns = np.flatnonzero(self.spin == s)
            if len(turns):
                out[side == s] = turns[0]
        return out

    def ran(self, actions: np.ndarray) -> None:
        """The actions (N,) that ran: a recovery turn sets the held direction, a policy
        action clears it (stop and other extras keep it)."""
        a = np.ascontiguousarray(actions, dtype=np.int64).reshape(-1)
        if a.size and (a.min() < 0 or a.max() >= self.k):
            raise ValueError(f"actions must be in [0, {self.k})")
        recovery_ran(a, self.kp, self.spin, self.held_for(len(a)))
