"""The run log (record/dump -> CSV + TensorBoard) and the state file's name prefixes."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from daac.agents.runlog import EPISODE_FIELDS, UPDATE_FIELDS, RunLog, cut_logs
from daac.agents.state import add_prefix, strip_prefix


def _episode(log: RunLog, n: int, ret: float, outcome: str) -> None:
    log.record("episode/index", n, exclude="tensorboard")
    log.record("episode/env_steps", 16 * n, exclude="tensorboard")
    log.record("episode/return", ret)
    log.record("episode/length", 7)
    log.record("episode/epsilon", 0.5)
    log.record("episode/wall_time", 1.23456, exclude="tensorboard")
    log.record("episode/outcome", outcome, exclude="tensorboard")
    log.record("episode/success", outcome == "success", exclude="csv")
    log.dump(16 * n)


def test_record_and_dump_feed_csv_and_tensorboard(tmp_path: Path) -> None:
    log = RunLog(tmp_path)
    _episode(log, 1, 1 / 3, "success")
    _episode(log, 2, -2.5, "collision")
    log.record("train/updates", 250, exclude="tensorboard")
    log.record("train/loss", 0.125)
    log.record("train/mean_q", 3.0)
    log.record("perf/updates_per_s", 812.345)
    log.record("perf/env_steps_per_s", 99.96)
    log.dump(32)
    log.close()

    with (tmp_path / "episodes.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == list(EPISODE_FIELDS)
    assert rows[1] == ["1", "16", "0.3333333333", "7", "0.5", "1.235", "success"]
    assert rows[2][2] == "-2.5" and rows[2][6] == "collision" and len(rows) == 3
    with (tmp_path / "updates.csv").open(newline="") as fh:
        urows = list(csv.reader(fh))
    assert urows == [list(UPDATE_FIELDS), ["250", "0.125", "3", "812.3", "100.0"]]

    tb = EventAccumulator(str(tmp_path / "tb"))
    tb.Reload()
    tags = set(tb.Tags()["scalars"])
    assert {"episode/return", "episode/success", "train/loss", "perf/updates_per_s"} <= tags
    assert not tags & {"episode/index", "episode/wall_time", "train/updates"}  # CSV only
    ret = tb.Scalars("episode/return")
    assert [e.step for e in ret] == [16, 32]
    np.testing.assert_allclose([e.value for e in ret], [1 / 3, -2.5], rtol=1e-6)
    assert [e.value for e in tb.Scalars("episode/success")] == [1.0, 0.0]


def test_dump_without_records_writes_nothing_and_logs_cut_back(tmp_path: Path) -> None:
    log = RunLog(tmp_path)
    log.dump(0)
    for n in range(1, 4):
        _episode(log, n, float(n), "timeout")
    log.close()
    assert cut_logs(tmp_path, {"episodes.csv": 2, "updates.csv": 5}) == {
        "episodes.csv": 2,
        "updates.csv": 0,
    }
    with (tmp_path / "episodes.csv").open(newline="") as fh:
        assert [r[0] for r in csv.reader(fh)] == ["episode", "1", "2"]


def test_prefix_helpers_round_trip_and_do_not_match_longer_names() -> None:
    tensors = {"w": 1, "b.x": 2}
    named = {**add_prefix("model", tensors), **add_prefix("target", {"w": 3}), "modelx.w": 4}
    assert named["model.b.x"] == 2
    assert strip_prefix("model", named) == tensors
    assert strip_prefix("target", named) == {"w": 3}
    assert strip_prefix("nstep", named) == {}


def test_git_commit_says_when_the_code_was_edited(tmp_path: Path) -> None:
    """Provenance (config.json, eval/bench JSON) must not label edited code with a clean sha."""
    import subprocess

    from daac.agents.runlog import git_commit

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
            cwd=tmp_path, check=True, capture_output=True, text=True,
        ).stdout.strip()  # fmt: skip

    assert git_commit(tmp_path) is None  # not a repository
    git("init", "-q")
    (tmp_path / "a.py").write_text("x = 1\n")
    git("add", "a.py")
    git("commit", "-q", "-m", "a")
    sha = git("rev-parse", "HEAD")
    assert git_commit(tmp_path) == sha
    (tmp_path / "new.py").write_text("untracked\n")
    assert git_commit(tmp_path) == sha  # untracked files are not the code that ran
    (tmp_path / "a.py").write_text("x = 2\n")
    assert git_commit(tmp_path) == f"{sha}+dirty"
