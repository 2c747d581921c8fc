"""The Navigation network (Fig. 3): two trained skills fused by a rule, no training.

Any model with ``q_and_v(obs: np.ndarray) -> (Q (N, A), V (N,))`` on numpy
arrays can be a skill (:class:`QModel`). :class:`TorchQModel` adapts the
daac networks (or any torch module with the same ``q_and_v``); for a
network without a value stream, wrap it so that ``V = max_a Q`` (the greedy
state value) -- see docs/composition.md.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt
import torch

from daac.compose.rules import Rule, weighs_avoid, weighs_goal
from daac.errors import DaacInputError
from daac.runtime.decision import Decision
from daac.runtime.inputs import observation_batch, whole_number
from daac.sim import constants as C


class QModel(Protocol):
    """A trained skill: Q-values and state value for a batch of raw observations."""

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q (N, A) and V (N,) as float arrays, for raw observations (N, ...)."""
        ...


class _TorchSkill(Protocol):
    """A torch module with ``q_and_v(tensor) -> (Q, V)`` (``daac.agents.networks.DuelingNet``)."""

    def eval(self) -> _TorchSkill: ...

    def q_and_v(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]: ...


class TorchQModel:
    """Adapts a torch module with ``q_and_v(tensor) -> (Q, V)`` to :class:`QModel`."""

    def __init__(self, module: _TorchSkill) -> None:
        self.module = module.eval()
        offset = getattr(module, "obs_offset", None)  # daac networks: one entry per input
        self.width = int(offset.numel()) if isinstance(offset, torch.Tensor) else None

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = np.asarray(obs, dtype=np.float32)
        if self.width is not None and (a.ndim != 2 or a.shape[1] != self.width):
            kind = getattr(self.module, "kind", "skill")
            raise DaacInputError(
                f"got shape {a.shape}",
                field=f"{kind} network input",
                expected=f"shape (N, {self.width}): what the network was trained on",
            )
        with torch.inference_mode():
            x = torch.as_tensor(a)
            q, v = self.module.q_and_v(x)
        return q.numpy().astype(np.float64), v.numpy().astype(np.float64).reshape(-1)


def _skill_output(
    name: str, out: tuple[npt.ArrayLike, npt.ArrayLike], n: int
) -> tuple[np.ndarray, np.ndarray]:
    """A skill's (Q (n, A), V (n,)) for ``n`` observations, A >= 1, or one DaacInputError:
    a user's QModel of other shapes broadcast into numpy's error, or (one row for
    n) into n copies of it without a word."""
    q, v = np.asarray(out[0], dtype=np.float64), np.asarray(out[1], dtype=np.float64)
    if q.ndim != 2 or q.shape[0] != n or q.shape[1] < 1 or v.size != n:
        raise DaacInputError(
            f"q_and_v gave Q of shape {q.shape} and V of shape {v.shape} for {n} observations",
            field=f"{name} skill",
            expected=f"Q of shape ({n}, A >= 1) and V of shape ({n},) (daac.compose.QModel)",
        )
    return q, v.reshape(n)


def _check_parts(goal: object, avoid: object, rule: object, exclude: object) -> None:
    """One DaacInputError for a Composer part of the wrong kind: a rule without
    ``weights`` (a name such as "daac": an AttributeError at the first decision), a
    skill without ``q_and_v`` (a torch module: wrap it in TorchQModel), an ``exclude``
    that is not action indices >= 0 (-1 left out the last action, 0.5 action 0)."""
    if not callable(getattr(rule, "weights", None)):
        raise DaacInputError(
            f"got {type(rule).__name__} {rule!r}",
            field="rule",
            expected="a rule object (daac.compose: DAAC(), QDecomposition(), ...); "
            "daac.eval.factory.make_policy builds one by name",
        )
    for name, model in (("goal", goal), ("avoid", avoid)):
        if model is not None and not callable(getattr(model, "q_and_v", None)):
            raise DaacInputError(
                f"got {type(model).__name__}, which has no q_and_v",
                field=name,
                expected="a QModel (q_and_v(obs) -> (Q, V)); TorchQModel(module) adapts a "
                "torch network",
            )
    items = exclude if isinstance(exclude, tuple | list) else None
    if items is None or not all(whole_number(i, lo=0) for i in items):
        raise DaacInputError(
            f"got {exclude!r}", field="exclude", expected="a tuple of action indices >= 0"
        )


class Composer:
    """Fuses a Goal and an Avoidance skill with a rule: ``Q = w_g Q_g + w_o Q_o``.

    Args:
        goal: skill on (d_g, phi_g); None if the rule never weighs it (avoid-only).
        avoid: skill on the lidar scan; None if the rule never weighs it
            (goal-only, or a fixed lambda of 0).
        rule: DAAC, Q-decomposition, goal-only, avoid-only or fixed lambda.
        d_l: eq. (18): ranges are clipped to this (metres) before the Avoidance
            network sees them; None feeds the raw scan.
        exclude: action indices eq. (17)'s argmax never picks (e.g. the stop of
            the ``spin-stop`` set, on which a memoryless policy parks for good).
    """

    def __init__(
        self,
        goal: QModel | None,
        avoid: QModel | None,
        rule: Rule,
        d_l: float | None = C.D_L,
        exclude: tuple[int, ...] = (),
    ) -> None:
        if d_l is not None and (
            isinstance(d_l, bool)
            or not isinstance(d_l, int | float | np.floating)
            or not (math.isfinite(d_l) and d_l > 0)
        ):
            raise DaacInputError(
                f"got {d_l!r}", field="d_l", expected="a clip distance > 0 m (eq. 18), or None"
            )
        _check_parts(goal, avoid, rule, exclude)
        for skill, model, used in (("goal", goal, weighs_goal), ("avoid", avoid, weighs_avoid)):
            if model is None and used(rule):
                raise DaacInputError(
                    f"the {rule.name!r} rule weighs the {skill} skill but none was given",
                    field=skill,
                    expected=f"a {skill} QModel (only a rule that never weighs it may omit it)",
                )
        self.goal = goal
        self.avoid = avoid
        self.rule = rule
        self.d_l = d_l
        self.exclude = tuple(int(i) for i in exclude)

    def decide(self, scan: npt.ArrayLike, goal_obs: npt.ArrayLike) -> Decision:
        """Decisions for scans (N, beams) in metres and goals (N, 2) = (d_g m, phi_g rad)."""
        scan, goal_obs = observation_batch(scan, goal_obs, goal_field="goal_obs")
        n = scan.shape[0]
        if self.avoid is not None:
            seen = np.minimum(scan, self.d_l) if self.d_l is not None else scan  # eq. (18)
            q_o, v_o = _skill_output("avoid", self.avoid.q_and_v(seen), n)
        if self.goal is not None:
            q_g, _ = _skill_output("goal", self.goal.q_and_v(goal_obs), n)
        if self.goal is not None and self.avoid is not None and q_g.shape != q_o.shape:
            raise DaacInputError(
                f"the goal skill has {q_g.shape[1]} actions, the avoid skill {q_o.shape[1]}",
                field="avoid",
                expected="two skills over one action table (eq. 14 adds their Q per action)",
            )
        if self.avoid is None:  # a rule that never weighs it: no Q_o, no V_o
            q_o, v_o = np.full_like(q_g, np.nan), np.full(n, np.nan)
        if self.goal is None:
            q_g = np.full_like(q_o, np.nan)
        w_g, w_o = self.rule.weights(v_o, goal_obs[:, 0].astype(np.float64))
        if self.goal is None:
            q = w_o[:, None] * q_o
        elif self.avoid is None:
            q = w_g[:, None] * q_g
        else:
            q = w_g[:, None] * q_g + w_o[:, None] * q_o  # eq. (14)
        if not np.isfinite(q).all():  # argmax would silently pick action 0
            raise DaacInputError(
                "the skills' Q-values are NaN or infinite for these observations",
                field="q",
                expected="finite Q-values from both networks",
            )
        if self.exclude:
            if max(self.exclude) >= q.shape[1] or len(self.exclude) >= q.shape[1]:
                raise DaacInputError(
                    f"exclude {list(self.exclude)} but the skills have {q.shape[1]} actions",
                    field="exclude",
                    expected=f"indices below {q.shape[1]}, leaving at least one action",
                )
            q[:, list(self.exclude)] = -np.inf
        action = np.argmax(q, axis=1)  # eq. (17)
        lam = np.divide(w_o, w_g, out=np.full_like(w_o, np.inf), where=w_g != 0)
        return Decision(action, lam, v_o, q_g, q_o, q)
