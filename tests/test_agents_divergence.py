"""A run whose loss or weights stop being finite stops there, as one error (review 19, item 1).

``--set learning_rate=1e10`` used to give NaN losses from the first logged update, a NaN
state checkpoint (``--resume`` carried on from NaN), a NaN ``model/`` every loader
refuses, ``stopped_by: episodes``, exit 0, and a sweep trial recorded as done.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from daac.agents.checkpoint import load_training_state
from daac.agents.divergence import TrainingDiverged
from daac.agents.launch import build_config, run_training
from test_agents_pqn import TINY as PQN_TINY
from test_inputs_cli import in_process, one_line_error

# a learning rate that makes every weight NaN within two updates; a tiny DQN run
HUGE = "1e10"
DQN_TINY = {"learning_starts": 64, "batch_size": 32, "num_envs": 1, "max_episode_steps": 30}


def _nothing_finished(run: Path) -> None:
    assert not (run / "model").exists() and not (run / "result.json").exists()


@pytest.mark.parametrize(
    ("preset", "sets"),
    [
        ("fast_goal", (*(f"{k}={v}" for k, v in DQN_TINY.items()),)),
        ("pqn_goal", (*(f"{k}={v}" for k, v in PQN_TINY.items()),)),
    ],
)
def test_a_diverging_run_is_one_error_and_writes_no_model(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str, sets: tuple[str, ...]
) -> None:
    run = tmp_path / "run"
    budget = ("--episodes", "30") if preset == "fast_goal" else ()
    args = [a for s in sets for a in ("--set", s)]
    res = in_process(capsys, "train", "goal", "--preset", preset, "--set",
                     f"learning_rate={HUGE}", *args, *budget, "--run-dir", str(run),
                     "--quiet", "--no-plot")  # fmt: skip
    line = one_line_error(res, f"{run}: learning_rate: training diverged: ")
    assert "(expected a finite loss: a learning_rate below 1e+10, in a new run)" in line, line
    assert "no model/ was written" in line and "no training state" in line, line
    _nothing_finished(run)
    assert not (run / "state").exists()  # no NaN state for --resume to carry on from


def _dqn_trainer(run: Path) -> object:
    from daac.agents.dqn import _Trainer

    overrides = {**DQN_TINY, "checkpoint_every_updates": 5, "total_episodes": 50}
    return _Trainer(build_config("goal", "fast_goal", overrides), run, False, False)


def _poison(model: torch.nn.Module) -> None:
    with torch.no_grad():
        next(model.parameters()).view(-1)[0] = math.nan


def _finite_state(run: Path) -> int:
    tensors, _, meta = load_training_state(run / "state")
    assert all(bool(torch.isfinite(t).all()) for t in tensors.values() if t.is_floating_point())
    return int(meta["counters"]["updates"])


def test_the_dqn_run_keeps_its_last_finite_checkpoint_and_says_so(tmp_path: Path) -> None:
    run = tmp_path / "run"
    trainer = _dqn_trainer(run)
    try:
        while not trainer.step():  # type: ignore[attr-defined]
            pass
        kept = trainer.updates  # type: ignore[attr-defined]
        _poison(trainer.model)  # type: ignore[attr-defined]
        with pytest.raises(TrainingDiverged) as err:  # the weights' check, before a save
            trainer.save_state()  # type: ignore[attr-defined]
        assert "the network's weights are not finite" in str(err.value)
        with pytest.raises(TrainingDiverged) as err:  # the loss' check, at the next update
            for _ in range(1000):
                trainer.step()  # type: ignore[attr-defined]
    finally:
        trainer.close()  # type: ignore[attr-defined]
    msg = str(err.value)
    assert f"the loss is nan at update {kept + 1} " in msg, msg
    assert f"its last training state, of update {kept}, whose weights are finite" in msg, msg
    assert _finite_state(run) == kept
    _nothing_finished(run)


def test_the_pqn_run_stops_at_the_update_whose_loss_is_not_finite(tmp_path: Path) -> None:
    from daac.agents.pqn import _PQN

    cfg = build_config(
        "goal", "pqn_goal", {**PQN_TINY, "checkpoint_every": 1, "max_episode_steps": 4}
    )
    trainer = _PQN(cfg, tmp_path / "run", False, False)  # type: ignore[arg-type]
    try:
        trainer.learn(*trainer.rollout())
        trainer.save_state()
        kept = trainer.updates
        _poison(trainer.model)
        with pytest.raises(TrainingDiverged, match="the network's weights are not finite"):
            trainer.evaluate()  # a NaN network is not evaluated against the bar
        with pytest.raises(TrainingDiverged) as err:
            trainer.learn(*trainer.rollout())
        assert trainer.updates == kept  # the bad rollout's updates are not counted
    finally:
        trainer.close()
    assert f"the loss is not finite at update {kept + 1} " in str(err.value), err.value
    assert f"of update {kept}, whose weights are finite" in str(err.value)
    assert _finite_state(tmp_path / "run") == kept


def test_a_diverging_sweep_trial_is_recorded_as_failed(tmp_path: Path) -> None:
    from daac.sweep.records import collect, run_and_record
    from daac.sweep.spec import parse_spec

    over = {**DQN_TINY, "total_episodes": 30, "learning_rate": float(HUGE)}
    spec = parse_spec({"skill": "goal", "preset": "fast_goal", "set": over})
    with pytest.raises(TrainingDiverged):
        run_and_record(spec, tmp_path, spec.trials()[0])
    (rec,) = collect(spec, tmp_path)
    assert rec["status"] == "failed" and "training diverged" in rec["error"], rec
    assert json.loads((tmp_path / "sweep.json").read_text())["trials"][0]["status"] == "failed"


def test_a_finite_run_is_unchanged(tmp_path: Path) -> None:
    """The checks stop nothing that learns: a tiny run still writes its model."""
    cfg = build_config("goal", "fast_goal", {**DQN_TINY, "total_episodes": 3})
    result = run_training(cfg, tmp_path / "run", progress=False)
    assert result["stopped_by"] == "episodes" and (tmp_path / "run" / "model").is_dir()
