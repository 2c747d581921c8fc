"""Learning runs: a short one that must clear a bar (fast), the full ones behind ``slow``."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from daac.agents.checkpoint import load_checkpoint
from daac.agents.config import PRESETS
from daac.agents.dqn import train
from daac.compose import Composer, GoalOnly, TorchQModel
from daac.eval.factory import SETUPS, make_policy
from daac.eval.metrics import summarize
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import run_episodes


class NoSkill:
    """A QModel with nothing to say (its weight is 0 under GoalOnly)."""

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((len(obs), 5)), np.zeros(len(obs))


def goal_policy(model_dir: Path) -> ComposedPolicy:
    goal, _ = load_checkpoint(model_dir, expect_kind="goal")
    return ComposedPolicy(Composer(TorchQModel(goal), NoSkill(), GoalOnly(), d_l=None))


def test_goal_network_learns_in_a_short_run(tmp_path: Path) -> None:
    cfg = dataclasses.replace(PRESETS["fast_goal"], total_episodes=600, exploration_fraction=0.4)
    result = train(cfg, tmp_path / "run", progress=False)
    s = summarize(
        run_episodes("goal-training", goal_policy(result.model_dir), episodes=50, seed=99)
    )
    assert s["success_rate"] >= 0.8, s


@pytest.mark.slow
def test_full_bars_of_the_shipped_weights() -> None:
    goal = run_episodes("goal-training", make_policy("goal"), episodes=1000, seed=31)
    assert summarize(goal)["success_rate"] >= 0.99
    assert sum(r.path_length for r in goal) / sum(r.shortest for r in goal) <= 1.25
    avoid = run_episodes(
        "avoid-training",
        make_policy("avoid", setup=replace(SETUPS["paper"], avoid_weights="avoid", d_l=None)),
        episodes=500,
        seed=32,
    )
    s = summarize(avoid)
    assert s["success_rate"] >= 0.90 and s["mean_return"] >= 10.0
    assert sum(r.path_length for r in avoid) / sum(0.2 * r.steps for r in avoid) >= 0.25


@pytest.mark.slow
@pytest.mark.parametrize("skill", ["goal", "avoid"])
def test_fast_preset_trains_to_its_bar(skill: str, tmp_path: Path) -> None:
    result = train(PRESETS[f"fast_{skill}"], tmp_path / skill, progress=False)
    model, _ = load_checkpoint(result.model_dir, expect_kind=skill)
    if skill == "goal":
        s = summarize(
            run_episodes("goal-training", goal_policy(result.model_dir), episodes=1000, seed=41)
        )
        assert s["success_rate"] >= 0.99
    else:
        from daac.compose import AvoidOnly

        pol = ComposedPolicy(Composer(NoSkill(), TorchQModel(model), AvoidOnly(), d_l=None))
        s = summarize(run_episodes("avoid-training", pol, episodes=500, seed=42))
        assert s["success_rate"] >= 0.90 and s["mean_return"] >= 10.0
