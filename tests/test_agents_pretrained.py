"""The weights shipped in the package load and pass a reduced version of the quality bars.

Seeds here were never used in training (training draws episodes from seeds 0..;
these use 2026121x). Full bars: `make test-all` (slow) and docs/TRAINING.md.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from daac.agents.pretrained import SHIPPED, WEIGHTS_DIR, load_weights
from daac.eval.factory import SETUPS, make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import frozen_episodes, run_episodes


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_weights_load_with_their_provenance(name: str) -> None:
    folder = WEIGHTS_DIR / name
    _model, meta = load_weights(name)
    assert meta["kind"] == SHIPPED[name]
    assert sum(p.stat().st_size for p in folder.iterdir()) < 5 * 2**20  # a few MB at most
    notes = (folder / "TRAINING.md").read_text()
    assert "daac train" in notes and "seed" in notes
    assert json.loads((folder / "model.json").read_text())["config"]["seed"] is not None


def test_goal_network_reduced_bar() -> None:
    res = run_episodes("goal-training", make_policy("goal"), episodes=100, seed=20261212)
    s = summarize(res)
    assert s["success_rate"] >= 0.99
    ratio = sum(r.path_length for r in res) / sum(r.shortest for r in res)
    assert ratio <= 1.25
    assert max(r.steps for r in res) <= 250


def test_avoidance_network_reduced_bar() -> None:
    # the network as trained: the raw 4 m scan (eq. 18 clipping is for composition)
    avoid = make_policy("avoid", setup=replace(SETUPS["paper"], avoid_weights="avoid", d_l=None))
    res = run_episodes("avoid-training", avoid, episodes=100, seed=20261213)
    s = summarize(res)
    assert s["success_rate"] >= 0.90  # 500 steps without a crash
    speed = sum(r.path_length for r in res) / sum(r.steps * 0.2 for r in res)
    assert speed >= 0.25
    assert s["mean_return"] >= 10.0


def test_e2e_network_drives() -> None:
    """The shipped end-to-end network reaches goals in unseen rooms (bench: 92% on cluttered)."""
    res = run_episodes("cluttered", make_policy("e2e"), episodes=8, seed=20261214)
    assert len(res) == 8 and all(np.isfinite(r.path_length) for r in res)
    assert sum(r.success for r in res) >= 4  # measured 7 of 8; a network that can't drive: ~0
    assert np.mean([r.mean_speed for r in res]) > 0.1  # m/s; measured 0.23 (0.4 at most)


def test_a_skill_fed_longer_scans_than_it_was_trained_on_warns() -> None:
    with pytest.warns(UserWarning, match="trained on scans of at most 2 m"):
        make_policy("daac", setup=replace(SETUPS["seek"], d_l=None))


def test_default_daac_composes_the_shipped_skills_better_than_qd() -> None:
    """40 rooms no benchmark or tuning run uses: DAAC ahead of QD, and most goals reached."""
    eps = frozen_episodes("cluttered", 40, 300_000)
    daac, qd = (
        summarize(run_episodes(eps, make_policy(n), episodes=40, seed=300_000))
        for n in ("daac", "qd")
    )
    assert daac["success_rate"] >= 0.75  # measured 0.85
    assert daac["success_rate"] > qd["success_rate"]  # measured 0.70
    assert daac["collision_rate"] < qd["collision_rate"]
