"""`daac train ... --resume` on a hand-edited state.json: one line naming file and field (issue 11).

Both trainers: the DQN one (``--preset fast_goal``) and the PQN one (the default
``pqn_goal``). Each case edits one field of a real run's ``state/state.json``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from test_inputs_cli import in_process, one_line_error

DQN = ("--preset", "fast_goal", "--episodes", "3")
PQN = (
    *("--set", "max_env_steps=512", "--set", "eval_every=512", "--set", "num_envs=8"),
    *("--set", "rollout_steps=8", "--set", "eval_episodes=8"),
)
TRAINERS = {"dqn": DQN, "pqn": PQN}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One finished goal run per trainer (its state is the resume point)."""
    from daac.cli import main

    base = tmp_path_factory.mktemp("runs")
    for name, args in TRAINERS.items():
        rc = main(["train", "goal", *args, "--run-dir", str(base / name), "--quiet", "--no-plot"])
        assert rc == 0 and (base / name / "state" / "state.json").is_file()
    return {name: base / name for name in TRAINERS}


def _edited(run: Path, dst: Path, path: str, value: Any) -> Path:
    """A copy of ``run`` whose state.json has ``path`` (dotted) set to ``value`` (DEL: removed)."""
    shutil.copytree(run, dst)
    file = dst / "state" / "state.json"
    doc = json.loads(file.read_text())
    *head, last = path.split(".")
    node = doc
    for key in head:
        node = node[key]
    if value == "DEL":
        del node[last]
    else:
        node[last] = value
    file.write_text(json.dumps(doc))
    return dst


def _resume(capsys: pytest.CaptureFixture[str], trainer: str, run_dir: Path, *more: str) -> Any:
    args = ["train", "goal", *TRAINERS[trainer], "--run-dir", str(run_dir), "--resume"]
    return in_process(capsys, *args, *more, "--quiet", "--no-plot")


BAD = [  # (field, hand-edited value, what the error says was expected)
    ("counters", "DEL", "a JSON object"),
    ("counters", "x", "a JSON object"),
    ("counters.episodes", "DEL", "a whole number >= 0"),
    ("counters.episodes", "5", "a whole number >= 0"),
    ("counters.episodes", -3, "a whole number >= 0"),
    ("counters.episodes", 2.5, "a whole number >= 0"),
    ("counters.episodes", True, "a whole number >= 0"),
    ("counters.env_steps", None, "a whole number >= 0"),
    ("counters.updates", "DEL", "a whole number >= 0"),
    ("counters.wall_time", "x", "a finite number >= 0"),
    ("counters.wall_time", -1.0, "a finite number >= 0"),
    ("numpy_rng", "x", "the PCG64 state a run saved"),
    ("numpy_rng", {}, "the PCG64 state a run saved"),
]
DQN_ONLY = [
    ("reset_seed", "x", "a whole number >= 0"),
    ("reset_seed", -1, "a whole number >= 0"),
    ("counters.next_checkpoint", "10000", "a whole number >= 0"),
    ("counters.loss_sum", "x", "a finite number (or null)"),
    ("counters.recent_outcomes", 5, "a list of strings"),
]
PQN_ONLY = [
    ("counters.reset_seed", -1, "a whole number >= 0"),
    ("counters.next_eval", "1024", "a whole number >= 0"),
    ("counters.last_eval", "x", "a JSON object"),
    ("counters.last_eval.success", "x", "a finite number"),
]
CASES = [("dqn", *c) for c in BAD + DQN_ONLY] + [("pqn", *c) for c in BAD + PQN_ONLY]


@pytest.mark.parametrize(("trainer", "field", "value", "expected"), CASES)
def test_hand_edited_state_json_is_one_error(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    trainer: str,
    field: str,
    value: Any,
    expected: str,
) -> None:
    run = _edited(runs[trainer], tmp_path / "run", field, value)
    res = _resume(capsys, trainer, run)
    one_line_error(res, f"state.json: {field}: ", f"(expected {expected})")
    assert ("missing" if value == "DEL" else f"got {json.dumps(value)}") in res.stderr


@pytest.mark.parametrize("trainer", TRAINERS)
def test_missing_optimizer_entry_is_named(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, runs: dict[str, Path], trainer: str
) -> None:
    run = _edited(runs[trainer], tmp_path / "run", "optimizer", "DEL")
    one_line_error(_resume(capsys, trainer, run), "state.json", "missing entry 'optimizer'")


@pytest.mark.parametrize(
    ("trainer", "field", "value", "more"),
    [
        ("dqn", "counters.loss_sum", None, ("--episodes", "4")),  # a NaN sum is saved as null
        ("pqn", "counters.last_eval.path_ratio", None, ("--set", "max_env_steps=1024")),
    ],
)
def test_what_the_trainers_write_still_resumes(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    trainer: str,
    field: str,
    value: Any,
    more: tuple[str, ...],
) -> None:
    run = _edited(runs[trainer], tmp_path / "run", field, value)
    res = _resume(capsys, trainer, run, *more)
    assert res.returncode == 0, res.stderr


def test_resume_without_preset_uses_the_runs_own_trainer(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, runs: dict[str, Path]
) -> None:
    """`daac train goal --run-dir DQN_RUN --resume` (no --preset): the default preset is a
    PQN one, but the run is resumed by the trainer that made it."""
    run = tmp_path / "run"
    shutil.copytree(runs["dqn"], run)
    args = ("train", "goal", "--run-dir", str(run), "--resume", "--episodes", "4")
    res = in_process(capsys, *args, "--quiet", "--no-plot")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["episodes"] == 4


@pytest.mark.parametrize(("trainer", "preset"), [("dqn", "pqn_goal"), ("pqn", "fast_goal")])
def test_resume_with_the_other_trainers_preset(
    capsys: pytest.CaptureFixture[str], runs: dict[str, Path], trainer: str, preset: str
) -> None:
    args = ("train", "goal", "--preset", preset, "--run-dir", str(runs[trainer]), "--resume")
    one_line_error(in_process(capsys, *args), "config.json: --preset", f"'{preset}'")


def test_nothing_to_resume_hints_a_runnable_command(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from daac.cli import build_parser

    res = in_process(capsys, "train", "goal", "--run-dir", str(tmp_path / "new"), "--resume")
    one_line_error(res, "state.json: nothing to resume")
    hint = res.stderr.split("`")[1]
    assert hint == f"daac train goal --run-dir {tmp_path / 'new'}"
    args = build_parser().parse_args(hint.split()[1:])  # the hint parses as a daac command
    assert (args.skill, args.resume) == ("goal", False)
