"""Session 23's test of the planner's rotation shim (docs/TRAINING.md, "Session 23").

The shim (``PlannerConfig.rotate_to_path`` / ``rotate_inside_turn``) asks the recovery
shield for an in-place turn toward the path. Its variants were looked at on session 10's
planner sets (:data:`~daac.eval.validation.PLANNER_SETS`, tuning data), the variant
picked there by :func:`~daac.eval.validation.pick_threshold`'s rule, and the verdict is
taken on :data:`ROTATION_SETS`, episodes no run had used: :data:`ROTATION_RULE`. The
second look (``rotate_inside_turn`` on top of the shipped shim) uses the same rule on
:data:`SECOND_ROTATION_SETS`, against ``path45``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from daac.eval.validation import EPS, ValidationSet, pooled
from daac.planning import PlannerConfig

ROTATION_VARIANTS: dict[str, PlannerConfig] = {  # each explicit: the defaults change
    "off": PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=False),
    "inside": PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=True),
    "path45": PlannerConfig(rotate_to_path=math.pi / 4, rotate_inside_turn=False),
    "path45+inside": PlannerConfig(rotate_to_path=math.pi / 4, rotate_inside_turn=True),
    "path90+inside": PlannerConfig(rotate_to_path=math.pi / 2, rotate_inside_turn=True),
}
"""The variants looked at on the planner sets; 45 degrees is Nav2's default
``angular_dist_threshold``. A tie goes to the one listed first (fewer or Nav2's)."""

ROTATION_SETS: dict[str, ValidationSet] = {
    "turtlebot3-world": ValidationSet("turtlebot3-world", 3_000_001, 150),
    "bookstore": ValidationSet("bookstore", 3_000_004, 150),
    "turtlebot3-world-unmapped": ValidationSet("turtlebot3-world-unmapped", 3_000_011, 150),
    "bookstore-unmapped": ValidationSet("bookstore-unmapped", 3_000_014, 150),
}
"""Session 23's verdict sets: the planner sets' four suites, 150 pairs each on seeds no run
had used (3000000s)."""

SECOND_ROTATION_SETS: dict[str, ValidationSet] = {
    name: ValidationSet(v.scenario, v.seed + 200_000, v.episodes)
    for name, v in ROTATION_SETS.items()
}
"""Session 23's second look (docs/TRAINING.md, "Session 23, rule 2"): the same suites and
sizes on seeds 3200001, 3200004, 3200011 and 3200014, which no run had used."""


@dataclass(frozen=True)
class RotationRule:
    """The shim is turned on by default if, behind the planner and the recovery shield,
    the chosen variant has no more pooled collisions than the shim off, at least
    ``margin`` more pooled success, and no set more than ``set_loss`` below."""

    margin: float = 0.01
    set_loss: float = 0.02

    def verdict(
        self, off: Mapping[str, Mapping[str, Any]], on: Mapping[str, Mapping[str, Any]]
    ) -> bool:
        """True if the shim ships on; ``off`` / ``on``: ``{set: summarize(...)}``."""
        (s_off, c_off), (s_on, c_on) = pooled(off), pooled(on)
        each = all(
            float(on[k]["success_rate"]) >= float(off[k]["success_rate"]) - self.set_loss - EPS
            for k in off
        )
        return c_on <= c_off + EPS and s_on >= s_off + self.margin - EPS and each


ROTATION_RULE = RotationRule()
"""Declared in docs/TRAINING.md ("Session 23") before its verdict runs."""
