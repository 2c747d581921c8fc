"""The action-table check of a checkpoint: the (v, w) table it was trained on must be the env's.

A network picks action *indices*; on a robot with another table the same index
is another motion, so a checkpoint is refused at load with one error naming
both tables (issue 9: "a checkpoint whose action table differs from the env's").
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from daac.errors import DaacInputError


def check_action_table(meta: Mapping[str, Any], env_actions: Any, file: str | Path) -> None:
    """One error naming both tables if the checkpoint's action table is not the env's.

    A checkpoint without a table (``actions`` null) of the env's size is
    accepted as Table 1 only if the env's table is Table 1's size.
    """
    env = np.asarray(env_actions, dtype=np.float64).reshape(-1, 2)
    stored = meta.get("actions")
    try:
        ckpt = np.asarray(stored, dtype=np.float64).reshape(-1, 2) if stored is not None else None
    except (TypeError, ValueError):
        raise DaacInputError(
            f"malformed action table {stored!r}", file=file, field="actions",
            expected="a list of [v m/s, w rad/s] pairs",
        ) from None  # fmt: skip
    num = (
        meta.get("network", {}).get("num_actions")
        if isinstance(meta.get("network"), dict)
        else None
    )
    same = (
        ckpt.shape == env.shape and bool(np.allclose(ckpt, env, atol=1e-9))
        if ckpt is not None
        else num in (None, len(env))
    )
    if not same:
        raise DaacInputError(
            f"the checkpoint's action table {_table_text(ckpt)} differs from the env's"
            f" {_table_text(env)}",
            file=file,
            field="actions",
            expected="a checkpoint trained on the env's action set (--action-set / robot.actions)",
        )


def _table_text(table: np.ndarray | None) -> str:
    if table is None:
        return "(none recorded)"
    return "[" + ", ".join(f"({v:g}, {w:g})" for v, w in table) + "]"
