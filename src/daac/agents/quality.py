"""Stopping at quality: greedy evaluation episodes and the bar they are checked against.

Shared by the fast trainer (``daac.agents.pqn``) and ``benchmarks/sb3_compare.py``, so
both sides of the comparison stop on the same test.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from daac.agents.pqn_config import QualityBar
from daac.sim import constants as C

EVAL_SEED_BASE = 3_000_000_000
"""Evaluation k resets its envs with seed EVAL_SEED_BASE + k, above every training reset
seed (drawn below 2**31): the stopping rule never sees training episodes."""


def passes(bar: QualityBar, m: dict[str, float]) -> bool:
    """True when the evaluation metrics ``m`` meet every set threshold of ``bar``."""
    checks = (
        (bar.min_success, lambda v: m["success"] >= v),
        (bar.max_collision, lambda v: m["collision"] <= v),
        (bar.min_speed, lambda v: m["speed"] >= v),
        (bar.max_path_ratio, lambda v: m["path_ratio"] <= v),
    )
    set_checks = [fn(v) for v, fn in checks if v is not None]
    return bool(set_checks) and all(set_checks)


def greedy_episodes(
    envs: Any, act: Callable[[np.ndarray], np.ndarray], seed: int, max_steps: int | None
) -> dict[str, float]:
    """One episode per sub-env of a daac vector env under ``act`` (obs -> actions), from
    ``reset(seed)``: the fractions ending in success / collision, the mean speed (m/s) and
    summed path / summed start-goal distance of the successes (goal envs; inf if none)."""
    obs, _ = envs.reset(seed=seed)
    m = envs.num_envs
    start = np.asarray(obs, dtype=np.float64)
    d0 = start[:, 0].copy() if start.ndim == 2 and start.shape[1] == 2 else np.ones(m)
    out = np.full(m, "", dtype=object)
    path, steps = np.zeros(m), np.ones(m)
    live = np.ones(m, dtype=bool)
    for _ in range((max_steps or 10_000) + 1):
        obs, _, te, tr, infos = envs.step(act(obs))
        fin = infos.get("final_info") or {}
        ended = live & (np.asarray(te) | np.asarray(tr))
        for i in np.flatnonzero(ended):
            out[i] = str(np.asarray(fin["outcome"])[i]) if "outcome" in fin else ""
            path[i] = float(np.asarray(fin["path_length"])[i]) if "path_length" in fin else 0
            steps[i] = float(np.asarray(fin["steps"])[i]) if "steps" in fin else 1
        live &= ~ended
        if not live.any():
            break
    ok = out == "success"
    ratio = path[ok].sum() / max(float(d0[ok].sum()), 1e-9)  # as the issue-3 bar
    return {
        "episodes": float(m),
        "success": float(ok.mean()),
        "collision": float((out == "collision").mean()),
        "speed": float(np.mean(path / np.maximum(steps, 1) / C.DT)),
        "path_ratio": float(ratio) if ok.any() else math.inf,
    }
