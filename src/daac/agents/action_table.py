"""The action-table check of a checkpoint: the (v, w) table it was trained on must be the env's.

A network picks action *indices*; on a robot with another table the same index
is another motion, so a checkpoint is refused at load with one error naming
both tables (issue 9: "a checkpoint whose action table differs from the env's").
The members of an ensemble must drive one table (:func:`recorded_table`,
:func:`same_table`): ``actions`` null there is the env's default table.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from daac.errors import DaacInputError
from daac.sim.action_sets import ACTION_SETS, DEFAULT_ACTION_SET


def check_action_table(meta: Mapping[str, Any], env_actions: Any, file: str | Path) -> None:
    """One error naming both tables if the checkpoint's action table is not the env's.

    A checkpoint without a table (``actions`` null: written before tables were
    recorded) drives Table 1 (:func:`recorded_table`), so it is accepted only
    by an env whose table is Table 1 -- not by any table of Table 1's size.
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
    if ckpt is None:
        implied = recorded_table(meta)  # Table 1, or None if the network's size does not fit it
        if implied is not None and _same(implied.reshape(-1, 2), env):
            return
        problem = (
            f"the checkpoint records no action table (null: Table 1,"
            f" {table_text(implied)}), which differs from the env's {table_text(env)}"
            if implied is not None
            else f"the checkpoint records no action table (null: Table 1) but has"
            f" {_num_actions(meta)} actions; the env's table is {table_text(env)}"
        )
        raise DaacInputError(
            problem,
            file=file,
            field="actions",
            expected=f"a checkpoint recording the env's table {table_text(env)}"
            " (--action-set / robot.actions); null is read as Table 1",
        )
    if not _same(ckpt, env):
        raise DaacInputError(
            f"the checkpoint's action table {table_text(ckpt)} differs from the env's"
            f" {table_text(env)}",
            file=file,
            field="actions",
            expected="a checkpoint trained on the env's action set (--action-set / robot.actions)",
        )


def _same(ckpt: np.ndarray, env: np.ndarray) -> bool:
    """A checkpoint's (K, 2) table is the env's (within 1e-9)."""
    return ckpt.shape == env.shape and bool(np.allclose(ckpt, env, atol=1e-9))


def _num_actions(meta: Mapping[str, Any]) -> Any:
    """The network's recorded action count (None if it records none)."""
    net = meta.get("network")
    return net.get("num_actions") if isinstance(net, Mapping) else None


def recorded_table(meta: Mapping[str, Any]) -> np.ndarray | None:
    """The table a checkpoint drives: its ``actions`` ((K, 2) pairs, or (K,) plain action
    numbers), or for ``actions`` null the env's default table (Table 1: what checkpoints
    written before tables were recorded drive) if the network's action count fits it;
    None (unknown) if not. ``meta`` is a loaded checkpoint's (``actions`` already checked)."""
    stored = meta.get("actions")
    if stored is not None:
        return np.asarray(stored, dtype=np.float64)
    default = np.asarray(ACTION_SETS[DEFAULT_ACTION_SET], dtype=np.float64)
    return default if _num_actions(meta) in (None, len(default)) else None


def same_table(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Two :func:`recorded_table` results are one table (within 1e-9; two unknowns are)."""
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.allclose(a, b, atol=1e-9, rtol=0.0))


def table_text(table: np.ndarray | None) -> str:
    """A table for an error message: ``[(v, w), ...]``, plain action numbers as they are."""
    if table is None:
        return "(none recorded)"
    if table.ndim != 2:
        return "[" + ", ".join(f"{a:g}" for a in table.reshape(-1)) + "]"
    return "[" + ", ".join(f"({v:g}, {w:g})" for v, w in table) + "]"
