"""The one interface every evaluated controller implements, and the composed ones.

A policy sees what ``daac/Navigation-v0`` observes -- ``{"scan": (N, beams),
"goal": (N, 2)}`` in metres / radians -- and returns one action index per
robot. It may explain its last decision in ``last`` (arrays of shape (N,) or
(N, A): e.g. ``lam``, ``v_o``, ``q_g``, ``q_o``) for recordings and pictures.

Bad observations: every shipped policy (composed, e2e, dwa) refuses, with one
DaacInputError naming ``scan`` or ``goal``, what no sensor gives: values that are
not real numbers, shapes that do not pair up, a negative range or distance, a
bearing outside [-pi, pi] (:mod:`daac.runtime.inputs`), a NaN or inf goal. A NaN
or inf beam is refused by the networks' policies; DWA reads it as no return.

Per-robot state (the SB3 ``episode_start`` contract). Row i of every ``act``
call is always robot slot i of the ``num`` announced by ``reset(num)``: the
runner passes all ``num`` rows every step, also for slots whose episode has
ended (their actions are ignored). When slots start a new episode the runner
calls ``episode_start(mask)`` with a (num,) bool mask (slot indices are refused:
cast to bool, [2] would read as robot 0), and a stateful policy
forgets those slots' memory (e.g. DWA's oscillation rule) and nobody
else's. ``episode_start`` is optional: a policy without it is stateless, and
:func:`episode_start` is the one place that calls it.

The action that ran: a wrapper that may replace a policy's actions (the
safety shield, :mod:`daac.safety`) tells it what ran with
``executed(actions)`` ((num,) int64, after each ``act``), so a policy whose
memory is about the robot's motion (``hold_turn``) remembers the action that
moved the robot, not its own pick. ``executed`` is optional too, and a
wrapper passes it on to the policy it wraps. Behind a shield with recovery
actions (``--shield-actions``) an index may lie beyond the policy's own
``actions``: an action only the shield runs (stop, rotate in place); a policy
that indexes its table there must allow for it.

Action table: a policy may declare the robot's (v, w) table it was made for
as ``actions`` ((K, 2) or None); the runner then drives a robot with that
table (e.g. the ``spin`` setup's Table 1 + stop + rotate in place).

Ranking (for the safety shield, :mod:`daac.safety`): a policy may rank its
actions, higher = better, as ``rank() -> (N, K)`` or ``last["q"]`` (N, K)
(composed policies: the fused Q of eq. 14; e2e: its Q). A policy without one
gets the shield's fallback: the allowed action nearest to its own in (v, w).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from daac.errors import DaacInputError
from daac.runtime.inputs import episode_mask, observation_fields, robot_count
from daac.sim.action_sets import action_table

if TYPE_CHECKING:  # the contract itself is torch-free
    from daac.compose import Composer


@runtime_checkable
class Policy(Protocol):
    """A batched navigation controller.

    It may also have ``params: dict[str, float]``, its constants (e.g. DAAC's
    ``c_t``), which recorded traces keep beside the episode.
    """

    name: str
    last: dict[str, np.ndarray]

    def reset(self, num: int) -> None:
        """Forget any per-robot state; ``num`` robots will be driven."""
        ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Actions (N,) int64 for the observations of N robots (N = ``num`` of reset)."""
        ...


def episode_start(policy: object, mask: np.ndarray) -> None:
    """Tell ``policy`` that the slots where ``mask`` (num,) is True begin a new episode.

    Calls ``policy.episode_start(mask)`` if it has one; a policy without it is
    stateless and needs nothing.
    """
    m = episode_mask(mask)  # a stateless policy's caller gets the same error
    fn = getattr(policy, "episode_start", None)
    if fn is not None:
        fn(m)


class ComposedPolicy:
    """A :class:`~daac.compose.Composer` as a Policy (daac, qd, goal, avoid, fixed lambda).

    ``hold_turn``: an in-place turn (v = 0, w != 0 in ``actions``) keeps its
    direction until the robot moves: the opposite one is left out of eq. (17)'s
    argmax. The direction is that of the action that ran (``executed``: the
    shield's when it replaced ours). A memoryless policy in a static world
    otherwise settles into left-right-left on the spot (docs/TRAINING.md, the
    spin-stop skills).
    """

    def __init__(
        self,
        composer: Composer,
        name: str | None = None,
        actions: tuple[tuple[float, float], ...] | None = None,
        hold_turn: bool = False,
    ) -> None:
        if not callable(getattr(composer, "decide", None)) or not hasattr(composer, "rule"):
            raise DaacInputError(  # an AttributeError on .rule, or at the first act
                f"got {type(composer).__name__} {composer!r}",
                field="composer",
                expected="a daac.compose.Composer (make_policy builds one by name)",
            )
        if actions is not None:  # [[1]] was numpy's reshape error; a name is a set's table
            actions = action_table(actions, field="actions")
        self.composer = composer
        self.name = name or composer.rule.name
        self.last: dict[str, np.ndarray] = {}
        self.actions = actions  # the (v, w) table its skills were trained on (None: any)
        self.weights: dict[str, str] = {}  # "goal"/"avoid" -> "REF sha256:..." (provenance)
        self.setup: str | None = None  # the factory setup it was built with, if any
        self.hold_turn = hold_turn
        table = np.asarray(actions if actions is not None else [], dtype=float).reshape(-1, 2)
        # (K,) +1 / -1 for an in-place turn left / right, 0 for an action that moves
        self._spin_sign = np.where(table[:, 0] == 0.0, np.sign(table[:, 1]), 0.0)
        if hold_turn and not self._spin_sign.any():
            raise ValueError("hold_turn needs an action table with in-place turns")
        self._spin: np.ndarray = np.zeros(0)  # (N,) direction of the in-place turn just taken

    @property
    def params(self) -> dict[str, float]:
        """The rule's numeric constants and d_l (recorded in traces; timelines draw c_T)."""
        rule = self.composer.rule
        out = (
            {
                f.name: float(getattr(rule, f.name))
                for f in dataclasses.fields(rule)  # type: ignore[arg-type]
                if isinstance(getattr(rule, f.name), int | float)
            }
            if dataclasses.is_dataclass(rule)
            else {}
        )
        if self.composer.d_l is not None and self.composer.avoid is not None:
            out["d_l"] = float(self.composer.d_l)  # eq. (18) clips the Avoidance input only
        return out

    def reset(self, num: int) -> None:
        self.last = {}
        self._spin = np.zeros(robot_count(num))

    def episode_start(self, mask: np.ndarray) -> None:
        """Forget the turn direction of the slots where ``mask`` is True (``hold_turn``)."""
        m = episode_mask(mask)
        if self._spin.shape == m.shape:
            self._spin[m] = 0.0

    def executed(self, actions: np.ndarray) -> None:
        """The actions (N,) that ran (a shield may have replaced ours): ``hold_turn``'s memory.

        A held turn is about the robot's motion: after the shield turned the robot
        left in place, turning right next would be left-right-left on the spot.
        """
        if self.hold_turn:  # an action outside our table (a shield's recovery) holds no turn
            a = np.asarray(actions, dtype=np.int64)
            inside = a < len(self._spin_sign)
            self._spin = np.where(inside, self._spin_sign[np.where(inside, a, 0)], 0.0)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        d = self.composer.decide(*observation_fields(obs))
        if self.hold_turn:
            if self._spin.shape != d.action.shape:
                self._spin = np.zeros(d.action.shape)
            reverse = self._spin[:, None] * self._spin_sign[None, :] < 0  # (N, K)
            d.q = np.where(reverse, -np.inf, d.q)
            d.action = np.argmax(d.q, axis=1)
            self._spin = self._spin_sign[d.action]
        has = {"v_o": self.composer.avoid, "q_g": self.composer.goal, "q_o": self.composer.avoid}
        last = {"lam": d.lam, "v_o": d.v_o, "q_g": d.q_g, "q_o": d.q_o, "q": d.q}
        # a skill the rule never weighs may be absent (goal-only: no V_o, Q_o)
        self.last = {k: v for k, v in last.items() if has.get(k, True) is not None}
        return d.action.astype(np.int64)
