"""Waypoint seeking in the fast trainer (``seek_prob``, ``seek_trace``; daac.agents.pqn)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import daac.agents.pqn as pqn
from daac.agents.launch import build_config
from daac.agents.pqn import _PQN, lambda_returns
from daac.agents.pqn_config import PQNConfig, pqn_config_from_dict
from daac.agents.pqn_update import seeker_cut
from daac.errors import DaacInputError

SMALL: dict[str, Any] = {
    "num_envs": 8,
    "rollout_steps": 16,
    "minibatches": 2,
    "eval_episodes": 1,
    "max_episode_steps": 40,
    "checkpoint_every": 10,
    "epsilon_start": 0.0,
    "epsilon_end": 0.0,
}


def test_a_cut_stops_the_return_where_the_next_step_was_another_policys() -> None:
    g, lam = 0.9, 0.5
    r = np.array([[1.0], [2.0], [3.0]], dtype=np.float32)
    nq = np.array([[10.0], [20.0], [30.0]], dtype=np.float32)
    no = np.zeros((3, 1), dtype=bool)
    cut = np.array([[True], [False], [False]])  # step 1's action was the seeker's
    out = lambda_returns(r, nq, no, no, g, lam, cut)[:, 0]
    g2 = 3 + g * 30
    g1 = 2 + g * ((1 - lam) * 20 + lam * g2)
    assert out == pytest.approx([1 + g * 10, g1, g2], rel=1e-6)
    assert lambda_returns(r, nq, no, no, g, lam, no) == pytest.approx(
        lambda_returns(r, nq, no, no, g, lam)
    )


def _shifted(seek: np.ndarray) -> np.ndarray:
    """seek one step earlier: row t is row t+1's, the last row False (by hand, not seeker_cut)."""
    out = np.zeros_like(seek)
    out[:-1] = seek[1:]
    return out


def test_the_seeker_cut_marks_the_step_before_each_seeker_step() -> None:
    seek = np.array([[False, True], [True, False], [False, True], [True, True]])
    cut = seeker_cut(seek)
    assert cut.tolist() == [[True, False], [False, True], [True, True], [False, False]]
    assert cut.dtype == np.bool_
    assert not seeker_cut(np.zeros((3, 2), dtype=bool)).any()
    assert seeker_cut(np.ones((3, 2), dtype=bool)).tolist() == [[True] * 2] * 2 + [[False] * 2]


def _trainer(tmp: Path, **over: Any) -> _PQN:
    cfg = build_config("avoid", "pqn_avoid_seek", {**SMALL, **over})
    assert isinstance(cfg, PQNConfig)
    return _PQN(cfg, tmp, resume=False, progress=False)


def test_the_seeker_drives_the_steps_it_is_given(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, seek_prob=1.0)
    assert trainer.seeker is not None
    picked: list[np.ndarray] = []
    own = trainer.seeker.actions

    def spy(pose: np.ndarray) -> np.ndarray:
        picked.append(own(pose))
        return picked[-1]

    trainer.seeker.actions = spy  # type: ignore[method-assign]
    try:
        _, act, _ = trainer.rollout()
    finally:
        trainer.close()
    assert np.array_equal(act.reshape(16, 8), np.stack(picked))
    assert len(np.unique(act)) > 1  # the waypoints are not all straight ahead


def test_seek_trace_cut_makes_every_return_one_step_when_the_seeker_drives_all(
    tmp_path: Path,
) -> None:
    def returns(name: str, **over: Any) -> np.ndarray:
        trainer = _trainer(tmp_path / name, seek_prob=1.0, **over)
        try:
            return trainer.rollout()[2]
        finally:
            trainer.close()

    cut = returns("cut")
    one_step = returns("lam0", lam=0.0)
    peng = returns("peng", seek_trace="peng")
    assert cut == pytest.approx(one_step, abs=1e-6)
    assert not np.allclose(peng, one_step, atol=1e-3)


def test_a_rollout_cuts_its_returns_the_step_before_the_seekers_steps(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[Any, ...]] = []
    real = pqn.lambda_returns

    def spy(*args: Any) -> np.ndarray:
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(pqn, "lambda_returns", spy)
    trainer = _trainer(tmp_path, seek_prob=0.5)  # epsilon 0: the coin never overrules
    try:
        _, _, g = trainer.rollout()
        seek = trainer.last_seek
    finally:
        trainer.close()
    assert len(calls) == 1
    *args, cut = calls[0]
    assert seek.shape == (16, 8) and 0.3 < seek.mean() < 0.7  # both kinds of step
    assert np.array_equal(cut, _shifted(seek))
    assert not np.array_equal(cut, seek)
    assert g.reshape(16, 8) == pytest.approx(real(*args, _shifted(seek)), abs=0.0)
    assert not np.allclose(g.reshape(16, 8), real(*args, seek), atol=1e-4)


def test_seek_config_errors() -> None:
    with pytest.raises(DaacInputError, match=r"seek_prob: invalid value 0.5.*ObstacleAvoidance"):
        pqn_config_from_dict({"seek_prob": 0.5}, base="pqn_goal")
    with pytest.raises(DaacInputError, match=r"seek_weights: invalid value 'avoid'.*Goal"):
        pqn_config_from_dict({"seek_weights": "avoid"}, base="pqn_avoid_seek")
    with pytest.raises(DaacInputError, match=r"seek_trace"):
        pqn_config_from_dict({"seek_trace": "watkins"}, base="pqn_avoid_seek")
