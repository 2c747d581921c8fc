"""Named action sets: the robot's discrete (v m/s, w rad/s) table as a config value.

``table1`` is the paper's (Table 1: five forward actions that never stop and
turn no tighter than a 0.33 m radius); every paper preset and shipped skill
uses it. ``spin-stop`` adds what a Turtlebot2 (Kobuki base) can also do --
stop and rotate in place -- so a robot that sees danger late can still stay
clear. Its first five actions are Table 1's, in order, so a Table 1 network
(e.g. the waypoint seeker's Goal network) still picks valid actions in it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from daac.errors import DaacInputError, unknown_choice
from daac.sim import constants as C

ActionTable = tuple[tuple[float, float], ...]

TABLE1: ActionTable = tuple((float(v), float(w)) for v, w in C.ACTIONS)
# Open choice: the in-place rotation rate. 0.6 rad/s turns a half circle in ~5 s
# (twice a4's rate; the Kobuki base does up to ~3 rad/s).
SPIN_RATE: float = 0.6
ACTION_SETS: dict[str, ActionTable] = {
    "table1": TABLE1,
    "spin-stop": (*TABLE1, (0.0, 0.0), (0.0, SPIN_RATE), (0.0, -SPIN_RATE)),
}
DEFAULT_ACTION_SET = "table1"


def action_table(
    spec: str | Sequence[Sequence[float]] | Any, *, field: str = "action_set"
) -> ActionTable:
    """An action table from a set name or an explicit list of (v, w) pairs.

    Raises:
        DaacInputError: an unknown name (with the nearest valid one) or a
            malformed table (not a non-empty list of finite (v, w) pairs).
    """
    if isinstance(spec, str):
        if spec not in ACTION_SETS:
            raise unknown_choice("action set", spec, ACTION_SETS, field=field)
        return ACTION_SETS[spec]
    expected = "a set name (" + " | ".join(ACTION_SETS) + ") or a list of [v m/s, w rad/s] pairs"
    try:
        rows = [tuple(float(x) for x in row) for row in spec]
    except (TypeError, ValueError):
        raise DaacInputError(
            f"malformed action set {spec!r}", field=field, expected=expected
        ) from None
    if not rows or any(len(r) != 2 or not all(math.isfinite(x) for x in r) for r in rows):
        raise DaacInputError(f"malformed action set {spec!r}", field=field, expected=expected)
    return tuple((r[0], r[1]) for r in rows)


def action_set_name(table: Sequence[Sequence[float]]) -> str | None:
    """The name of a known set equal to ``table`` (within 1e-9), or None."""
    rows = [tuple(map(float, r)) for r in table]
    for name, known in ACTION_SETS.items():
        if len(known) == len(rows) and all(
            abs(a - b) <= 1e-9
            for ra, rb in zip(known, rows, strict=True)
            for a, b in zip(ra, rb, strict=True)
        ):
            return name
    return None
