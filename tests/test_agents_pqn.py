"""The fast Q(lambda) trainer: returns, a tiny run, stop at quality, resume bit for bit."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from daac.agents.checkpoint import load_checkpoint
from daac.agents.launch import build_config, run_training
from daac.agents.pqn import lambda_returns
from daac.agents.pqn_config import PQN_PRESETS, QualityBar, pqn_config_from_dict
from daac.agents.quality import passes
from daac.errors import DaacInputError

TINY = {
    "num_envs": 8,
    "rollout_steps": 8,
    "minibatches": 2,
    "max_env_steps": 1024,
    "eval_every": 512,
    "eval_episodes": 8,
    "max_episode_steps": 40,
    "checkpoint_every": 10,
}


def test_lambda_returns_by_hand() -> None:
    g, lam = 0.9, 0.5
    r = np.array([[1.0], [2.0], [3.0]], dtype=np.float32)
    nq = np.array([[10.0], [20.0], [30.0]], dtype=np.float32)
    no = np.zeros((3, 1), dtype=bool)
    out = lambda_returns(r, nq, no, no, g, lam)[:, 0]
    g2 = 3 + g * 30
    g1 = 2 + g * ((1 - lam) * 20 + lam * g2)
    g0 = 1 + g * ((1 - lam) * 10 + lam * g1)
    assert out == pytest.approx([g0, g1, g2], rel=1e-6)
    # a termination at t = 1: no bootstrap there, and t = 0 does not see past it
    term = np.array([[False], [True], [False]])
    out = lambda_returns(r, nq, term, term, g, lam)[:, 0]
    assert out[1] == pytest.approx(2.0)
    assert out[0] == pytest.approx(1 + g * ((1 - lam) * 10 + lam * 2.0))
    # a truncation at t = 1 bootstraps from next_q (the final observation's value) only
    out = lambda_returns(r, nq, no, term, g, lam)[:, 0]
    assert out[1] == pytest.approx(2 + g * 20)
    # lambda = 0 is the one-step target of eq. (7)
    out = lambda_returns(r, nq, no, no, g, 0.0)[:, 0]
    assert out == pytest.approx([1 + g * 10, 2 + g * 20, 3 + g * 30])


def test_bar() -> None:
    m = {"success": 0.995, "collision": 0.05, "speed": 0.27, "path_ratio": 1.1}
    assert passes(QualityBar(min_success=0.99, max_path_ratio=1.25), m)
    assert not passes(QualityBar(min_success=0.999), m)
    assert not passes(QualityBar(max_collision=0.1, min_speed=0.3), m)
    assert not passes(QualityBar(), m)  # an empty bar never stops a run


def test_config_errors() -> None:
    with pytest.raises(DaacInputError, match=r"lamb: unknown key.*did you mean 'lam'"):
        pqn_config_from_dict({"lamb": 0.5})
    with pytest.raises(DaacInputError, match=r"lam: invalid value 5"):
        pqn_config_from_dict({"lam": 5}, base="pqn_goal")
    with pytest.raises(DaacInputError, match=r"bar\.min_sucess"):
        pqn_config_from_dict({"bar": {"min_sucess": 1}})
    with pytest.raises(DaacInputError, match=r"preset 'pqn_avoid' trains"):
        build_config("goal", "pqn_avoid", {})
    for cfg in PQN_PRESETS.values():
        assert pqn_config_from_dict(cfg.to_dict()) == cfg


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return [
            {k: v for k, v in r.items() if k not in ("wall_time", "env_steps_per_s")}
            for r in csv.DictReader(fh)
        ]


def test_tiny_run_writes_a_loadable_model_and_stops_at_quality(tmp_path: Path) -> None:
    cfg = build_config("goal", "pqn_goal", {**TINY, "bar": {"min_success": 0.0}})
    res = run_training(cfg, tmp_path / "run", progress=False)
    assert res["stopped_by"] == "quality" and res["env_steps"] == 512  # the first evaluation
    model, meta = load_checkpoint(tmp_path / "run" / "model", expect_kind="goal")
    assert meta["config"]["trainer"] == "pqn" and model(torch.zeros(3, 2)).shape == (3, 5)
    # the DQN trainer's writer (run_output): result.json is the returned dict, the
    # checkpoint's metrics are it without the paths, its input scaling is the network's
    assert json.loads((tmp_path / "run" / "result.json").read_text()) == res
    assert meta["metrics"] == {k: v for k, v in res.items() if k not in ("run_dir", "model_dir")}
    scale = [float(v) for v in model.obs_scale]
    assert meta["input"]["obs_scale"] == meta["network"]["obs_scale"] == scale
    assert len(meta["actions"]) == 5 and meta["config"] == cfg.to_dict()
    evals = _rows(tmp_path / "run" / "evals.csv")
    assert len(evals) == 1 and evals[0]["passed"] == "1"
    assert len(_rows(tmp_path / "run" / "episodes.csv")) == res["episodes"] > 0
    with pytest.raises(DaacInputError, match="already holds a run"):
        run_training(cfg, tmp_path / "run", progress=False)


def test_a_layer_norm_goal_net_is_a_config_value_its_checkpoint_records(tmp_path: Path) -> None:
    net = {"kind": "goal", "layer_norm": True}  # `daac train goal --set network.layer_norm=true`
    cfg = build_config("goal", "pqn_goal", {**TINY, "network": net, "bar": {"min_success": 0.0}})
    run_training(cfg, tmp_path / "run", progress=False)
    model, meta = load_checkpoint(tmp_path / "run" / "model", expect_kind="goal")
    assert meta["network"]["layer_norm"] is True and meta["config"]["network"] == net
    assert sum(isinstance(m, torch.nn.LayerNorm) for m in model.modules()) == 4
    # model.json without the flag no longer fits the weights: refused, naming a tensor
    path = tmp_path / "run" / "model" / "model.json"
    doc = json.loads(path.read_text())
    del doc["network"]["layer_norm"]
    path.write_text(json.dumps(doc))
    with pytest.raises(
        DaacInputError, match=r"model\.safetensors: tensor 'value\.2\.weight' is missing"
    ):
        load_checkpoint(tmp_path / "run" / "model", expect_kind="goal")


def test_bfloat16_updates_are_applied_and_learn(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match="update_dtype"):
        pqn_config_from_dict({"update_dtype": "float16"}, base="pqn_goal")
    nets = {}
    for dtype in ("float32", "bfloat16"):
        cfg = build_config("goal", "pqn_goal", {**TINY, "update_dtype": dtype})
        res = run_training(cfg, tmp_path / dtype, progress=False)
        assert res["updates"] > 0
        rows = _rows(tmp_path / dtype / "updates.csv")
        assert all(np.isfinite(float(r["loss"])) for r in rows)
        nets[dtype] = load_checkpoint(tmp_path / dtype / "model", expect_kind="goal")[0]
        assert load_checkpoint(tmp_path / dtype / "model")[1]["config"]["update_dtype"] == dtype
    # same seed, same episodes: only the update's precision differs, and it shows
    w32, w16 = (torch.cat([p.detach().flatten() for p in n.parameters()]) for n in nets.values())
    assert not torch.equal(w32, w16)
    assert float((w32 - w16).norm() / w32.norm()) < 0.5  # close, not unrelated


class Killed(Exception):
    pass


@pytest.mark.parametrize("preset", ["pqn_avoid", "pqn_avoid_seek"])
def test_resume_after_a_kill_continues_bit_for_bit(tmp_path: Path, preset: str) -> None:
    cfg = build_config("avoid", preset, {**TINY, "seed": 3})
    straight = run_training(cfg, tmp_path / "a", progress=False)
    assert straight["stopped_by"] == "max_env_steps"

    def kill(rollouts: int, checkpointed: bool) -> None:
        if rollouts == 13:  # three rollouts after the checkpoint at 10
            raise Killed

    from daac.agents.pqn import train_pqn

    with pytest.raises(Killed):
        train_pqn(cfg, tmp_path / "b", progress=False, callback=kill)
    assert not (tmp_path / "b" / "result.json").exists()
    resumed = run_training(cfg, tmp_path / "b", resume=True, progress=False)
    assert resumed["env_steps"] == straight["env_steps"] == 1024
    a, _ = load_checkpoint(tmp_path / "a" / "model", expect_kind="avoid")
    b, _ = load_checkpoint(tmp_path / "b" / "model", expect_kind="avoid")
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k
    for name in ("episodes.csv", "updates.csv", "evals.csv"):
        assert _rows(tmp_path / "a" / name) == _rows(tmp_path / "b" / name), name
    assert len(_rows(tmp_path / "a" / "episodes.csv")) > 0


@pytest.mark.slow
def test_pqn_goal_reaches_a_reduced_bar(tmp_path: Path) -> None:
    """The default goal preset stops at quality and then passes 200 unseen episodes."""
    from daac.eval.factory import make_policy
    from daac.eval.runner import run_episodes

    res = run_training(build_config("goal", None, {}), tmp_path / "run", progress=False)
    assert res["stopped_by"] == "quality"
    weights = tmp_path / "w"
    weights.mkdir()
    (weights / "goal").symlink_to(tmp_path / "run" / "model")
    from daac.agents.pretrained import weights_path

    (weights / "avoid-seek").symlink_to(weights_path("avoid-seek"))
    out = run_episodes(
        "goal-training", make_policy("goal", weights_dir=weights), episodes=200, seed=7
    )
    assert sum(r.outcome == "success" for r in out) >= 196
    assert sum(r.path_length for r in out) / sum(r.shortest for r in out) <= 1.25


@pytest.mark.slow
def test_default_avoid_preset_reaches_a_reduced_bar(tmp_path: Path) -> None:
    """`daac train avoid`'s preset (pqn_avoid_ln) stops at quality; then 200 unseen rooms
    of Fig. 5 (seed 43): >= 85% survive 500 steps at >= 0.25 m/s (issue 3: 90%, 0.25)."""
    from daac.compose import AvoidOnly, Composer, TorchQModel
    from daac.eval.policy import ComposedPolicy
    from daac.eval.runner import run_episodes

    class NoSkill:
        def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.zeros((len(obs), 5)), np.zeros(len(obs))

    res = run_training(build_config("avoid", None, {}), tmp_path / "run", progress=False)
    assert res["stopped_by"] == "quality"
    model, _ = load_checkpoint(tmp_path / "run" / "model", expect_kind="avoid")
    pol = ComposedPolicy(Composer(NoSkill(), TorchQModel(model), AvoidOnly(), d_l=None))
    out = run_episodes("avoid-training", pol, episodes=200, seed=43)
    assert sum(r.outcome == "success" for r in out) >= 170
    assert sum(r.path_length for r in out) / sum(0.2 * r.steps for r in out) >= 0.25


def test_on_eval_sees_every_evaluation_as_logged(tmp_path: Path) -> None:
    """``train_pqn(on_eval=...)``: what benchmarks/sb3_compare.py prints progress from."""
    from daac.agents.pqn import train_pqn

    seen: list[tuple[int, dict[str, float]]] = []
    cfg = build_config("goal", "pqn_goal", {**TINY, "bar": {"min_success": 2.0}})  # never met
    res = train_pqn(cfg, tmp_path / "run", progress=False, on_eval=lambda s, r: seen.append((s, r)))
    rows = _rows(tmp_path / "run" / "evals.csv")
    assert res["stopped_by"] == "max_env_steps" and len(seen) == len(rows) == 2  # 1024 / 512
    for (steps, figures), row in zip(seen, rows, strict=True):
        assert steps == int(row["env_steps"])
        assert figures["success"] == pytest.approx(float(row["success"]), rel=1e-5)
        assert figures["speed"] == pytest.approx(float(row["speed"]), rel=1e-5)
        assert figures["passed"] == float(row["passed"]) == 0.0
