"""The one interface every evaluated controller implements, and the composed ones.

A policy sees what ``daac/Navigation-v0`` observes -- ``{"scan": (N, beams),
"goal": (N, 2)}`` in metres / radians -- and returns one action index per
robot. It may explain its last decision in ``last`` (arrays of shape (N,) or
(N, A): e.g. ``lam``, ``v_o``, ``q_g``, ``q_o``) for recordings and pictures.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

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
        """Actions (N,) int64 for the observations of N robots."""
        ...


class ComposedPolicy:
    """A :class:`~daac.compose.Composer` as a Policy (daac, qd, goal, avoid, fixed lambda)."""

    def __init__(self, composer: Composer, name: str | None = None) -> None:
        self.composer = composer
        self.name = name or composer.rule.name
        self.last: dict[str, np.ndarray] = {}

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
        if self.composer.d_l is not None:
            out["d_l"] = float(self.composer.d_l)
        return out

    def reset(self, num: int) -> None:
        self.last = {}

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        d = self.composer.decide(obs["scan"], obs["goal"])
        self.last = {"lam": d.lam, "v_o": d.v_o, "q_g": d.q_g, "q_o": d.q_o}
        return d.action.astype(np.int64)
