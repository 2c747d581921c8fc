"""The weights shipped in the package load and pass a reduced version of the quality bars.

Seeds here were never used in training (training draws episodes from seeds 0..;
these use 2026121x). Full bars: `make test-all` (slow) and docs/TRAINING.md.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from daac.agents.pretrained import SHIPPED, WEIGHTS_DIR, load_weights, resolve_weights
from daac.errors import DaacInputError
from daac.eval.factory import SETUPS, make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import frozen_episodes, run_episodes


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_weights_load_with_their_provenance(name: str) -> None:
    folder = WEIGHTS_DIR / name
    _model, meta = load_weights(name)
    assert meta["kind"] == SHIPPED[name]
    # a few MB at most (a network is 0.9 MB; the default since session 18 has seven)
    assert sum(p.stat().st_size for p in folder.rglob("*")) < 8 * 2**20
    notes = (folder / "TRAINING.md").read_text()
    assert "daac train" in notes and "seed" in notes
    metas = sorted(folder.rglob("model.json"))  # an ensemble: one per member
    assert metas and all(json.loads(m.read_text())["config"]["seed"] is not None for m in metas)


def test_a_misspelt_shipped_name_gets_the_nearest_one(tmp_path: Path) -> None:
    """A bare name that is no shipped network and no folder: the nearest shipped name of
    the kind asked for; a path that does not exist gets no guess."""
    with pytest.raises(DaacInputError) as e:
        resolve_weights("avoid-partner-mn", kind="avoid", field="--avoid-weights")
    assert "--avoid-weights: no such weights folder" in str(e.value)
    assert "did you mean 'avoid-partner-min'?" in str(e.value), e.value
    with pytest.raises(DaacInputError) as e:
        resolve_weights(f"{tmp_path}/avoid-partner-mn", kind="avoid")
    assert "did you mean" not in str(e.value), e.value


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
    """The tuning sets' first 40 cluttered rooms (seed 300000; never the benchmark's): DAAC
    ahead of QD, and most goals reached."""
    eps = frozen_episodes("cluttered", 40, 300_000)
    daac, qd = (
        summarize(run_episodes(eps, make_policy(n), episodes=40, seed=300_000))
        for n in ("daac", "qd")
    )
    assert daac["success_rate"] >= 0.75  # 0.975 (`partner-berth`; `partner-min` 1.0)
    assert daac["success_rate"] > qd["success_rate"]  # QD 0.825 (`partner-min` 0.875)
    # measured 0 and 0 (`partner-min`: 0 and 0.025; `ensemble`: 0.10 and 0.20): no more
    # collisions than QD, and few
    assert daac["collision_rate"] <= qd["collision_rate"]
    assert daac["collision_rate"] <= 0.05


def test_the_robust_setup_is_the_training_worlds_skill_with_the_seek_constants() -> None:
    """`robust` = avoid-robust (trained on training-worlds) + seek's k_D, c_T, d_l, D_g
    (declared in docs/TRAINING.md before the runs: not re-tuned), on Table 1's actions."""
    from daac.eval.factory import policy_for_row, setup_named
    from daac.sim.action_sets import action_table

    robust, seek = setup_named("robust"), setup_named("seek")
    assert robust.avoid_weights == "avoid-robust"
    assert (robust.k_d, robust.c_t, robust.d_l, robust.d_close) == (
        seek.k_d, seek.c_t, seek.d_l, seek.d_close,
    )  # fmt: skip
    meta = json.loads((WEIGHTS_DIR / "avoid-robust" / "model.json").read_text())
    assert meta["config"]["env_kwargs"]["scenario"] == "training-worlds"
    assert meta["input"]["scan"]["range_max"] == robust.d_l  # trained on the clipped scan
    np.testing.assert_array_equal(meta["actions"], action_table(robust.action_set))
    policy = policy_for_row("daac-robust")
    assert policy.name == "daac-robust"
    assert policy.weights["avoid"].startswith("avoid-robust sha256:")
    assert policy.weights["avoid"].endswith(meta["weights"]["sha256"])
    assert policy.weights["avoid"] != make_policy("daac", setup="seek").weights["avoid"]


def test_the_robust_skill_drives_held_out_training_worlds() -> None:
    """avoid-robust alone on 16 held-out training-worlds episodes (seed 20261215; the
    selection run, 300 episodes of seed 300000, gave 50% survival: docs/TRAINING.md)."""
    avoid = make_policy("avoid", setup="robust")
    s = summarize(run_episodes("training-worlds", avoid, episodes=16, seed=20261215))
    assert s["success_rate"] >= 0.25  # measured 7 of 16 (avoid-seek: 5 of 16)
    assert s["mean_speed"] > 0.15  # m/s; measured 0.206
