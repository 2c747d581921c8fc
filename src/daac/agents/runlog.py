"""The run log: one ``record(key, value)`` logger feeding the CSV logs and TensorBoard.

As in Stable-Baselines3's logger, the trainer records values under keys
(``"episode/return"``, ``"train/loss"``, ...) and calls :meth:`RunLog.dump`
once per finished episode / log interval: every table whose columns were
recorded gets one CSV row, every recorded number one TensorBoard scalar at the
dump's step (env steps). ``exclude="tensorboard"`` or ``exclude="csv"`` keeps
a value out of one of them.

Also here: what a run reports (:class:`TrainResult`, :class:`TrainProgress`), the rich
progress bar, the run metadata (versions, git commit) and
:func:`read_episodes_csv`.
"""

from __future__ import annotations

import csv
import io
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch

from daac.agents.checkpoint import atomic_write_bytes


@dataclass(frozen=True)
class Column:
    """One CSV column: its header, the record key that fills it and the cell's format spec."""

    name: str
    key: str
    fmt: str


# "outcome" is the env's final_info["outcome"] (success | collision | timeout), "" if absent.
EPISODE_COLUMNS = (
    Column("episode", "episode/index", "d"),
    Column("env_steps", "episode/env_steps", "d"),
    Column("return", "episode/return", ".10g"),
    Column("length", "episode/length", "d"),
    Column("epsilon", "episode/epsilon", ".10g"),
    Column("wall_time", "episode/wall_time", ".3f"),
    Column("outcome", "episode/outcome", "s"),
)
UPDATE_COLUMNS = (
    Column("update", "train/updates", "d"),
    Column("loss", "train/loss", ".10g"),
    Column("mean_q", "train/mean_q", ".10g"),
    Column("updates_per_s", "perf/updates_per_s", ".1f"),
    Column("env_steps_per_s", "perf/env_steps_per_s", ".1f"),
)
EPISODE_FIELDS = tuple(c.name for c in EPISODE_COLUMNS)
UPDATE_FIELDS = tuple(c.name for c in UPDATE_COLUMNS)
EPISODES_CSV, UPDATES_CSV = "episodes.csv", "updates.csv"
TABLES: dict[str, tuple[Column, ...]] = {EPISODES_CSV: EPISODE_COLUMNS, UPDATES_CSV: UPDATE_COLUMNS}


class CsvLog:
    """An append-only CSV file that can be cut back to N data rows on resume."""

    def __init__(self, path: Path, fields: tuple[str, ...]) -> None:
        self.path = path
        self.fields = fields
        new = not path.exists() or path.stat().st_size == 0
        self.fh = path.open("a", newline="", encoding="utf-8")
        self.writer = csv.writer(self.fh)
        if new:
            self.writer.writerow(fields)
            self.fh.flush()

    @staticmethod
    def truncate(path: Path, rows: int, fields: tuple[str, ...]) -> int:
        """Keep the header and the first ``rows`` complete data rows; returns rows kept."""
        if not path.exists():
            atomic_write_bytes(path, (",".join(fields) + "\r\n").encode())
            return 0
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines(keepends=True)
        complete = [ln for ln in lines if ln.endswith("\n")]
        kept = complete[: rows + 1]
        atomic_write_bytes(path, "".join(kept).encode("utf-8"))
        return max(len(kept) - 1, 0)

    def row(self, values: Iterable[Any]) -> None:
        self.writer.writerow(values)

    def sync(self) -> None:
        """Flush and fsync: rows before a state checkpoint must be on disk."""
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


class RunLog:
    """``record(key, value)`` then ``dump(step)``: CSV rows in run_dir and TensorBoard in tb/.

    Args:
        run_dir: where ``episodes.csv``, ``updates.csv`` and ``tb/`` live (appended to).
        purge_step: on resume, TensorBoard events at or after this step are dropped.
    """

    def __init__(self, run_dir: Path, purge_step: int | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.csv = {name: CsvLog(run_dir / name, _fields(cols)) for name, cols in TABLES.items()}
        self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=purge_step)
        self._csv_values: dict[str, Any] = {}
        self._tb_values: dict[str, Any] = {}

    def record(self, key: str, value: Any, exclude: str | tuple[str, ...] = ()) -> None:
        """Log ``value`` under ``key`` at the next dump; ``exclude``: "csv" and/or "tensorboard"."""
        if "csv" not in exclude:
            self._csv_values[key] = value
        if "tensorboard" not in exclude:
            self._tb_values[key] = value

    def dump(self, step: int) -> None:
        """Write what was recorded: one row per table it fills, TensorBoard scalars at ``step``."""
        values = self._csv_values
        for name, cols in TABLES.items():
            if any(c.key in values for c in cols):
                self.csv[name].row(format(values[c.key], c.fmt) for c in cols)
        for key, value in self._tb_values.items():
            self.tb.add_scalar(key, value, step)
        self._csv_values = {}
        self._tb_values = {}

    def sync(self) -> None:
        """Everything dumped so far on disk (before a state checkpoint)."""
        for log in self.csv.values():
            log.sync()

    def close(self) -> None:
        for log in self.csv.values():
            log.close()
        self.tb.close()


def _fields(columns: tuple[Column, ...]) -> tuple[str, ...]:
    return tuple(c.name for c in columns)


def cut_logs(run_dir: Path, rows: dict[str, int]) -> dict[str, int]:
    """Cut each CSV table back to ``rows[name]`` data rows (resume); returns the rows kept."""
    return {
        name: CsvLog.truncate(run_dir / name, n, _fields(TABLES[name])) for name, n in rows.items()
    }


def read_episodes_csv(run_dir: str | Path) -> dict[str, np.ndarray]:
    """episodes.csv as a dict of column arrays (float64; text columns such as outcome: str)."""
    path = Path(run_dir) / EPISODES_CSV
    text = path.read_text(encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return {k: np.zeros(0) for k in EPISODE_FIELDS}
    header, body = rows[0], [r for r in rows[1:] if r]
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        column = [r[i] for r in body]
        try:
            out[name] = np.asarray([float(v) for v in column], dtype=np.float64)
        except ValueError:  # a text column (outcome)
            out[name] = np.asarray(column, dtype=str)
    return out


@dataclass(frozen=True)
class TrainResult:
    """What a finished (or stopped) training run achieved; no evaluation episodes."""

    run_dir: Path
    model_dir: Path  # final model checkpoint (run_dir/model)
    episodes: int
    env_steps: int
    updates: int
    wall_time: float  # seconds, summed over resumed sessions
    updates_per_s: float  # updates / wall_time
    env_steps_per_s: float  # env steps / wall_time
    update_time: float  # seconds spent in gradient updates (this session)
    env_time: float  # seconds spent stepping envs (this session)
    mean_return_last100: float  # NaN before the first episode ends
    stopped_by: str  # "episodes" | "max_env_steps" | "max_updates"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict."""
        d = asdict(self)
        d["run_dir"], d["model_dir"] = str(self.run_dir), str(self.model_dir)
        if not math.isfinite(d["mean_return_last100"]):
            d["mean_return_last100"] = None
        return d


@dataclass(frozen=True)
class TrainProgress:
    """Handed to ``train(..., callback=)`` after every vector step."""

    episodes: int
    env_steps: int
    updates: int
    epsilon: float
    checkpointed: bool  # a training-state checkpoint was written in this step


# -- the console ----------------------------------------------------------------------------


#: Seconds between progress lines when the console is not a terminal.
LOG_EVERY_S = 10.0


class ProgressBar:
    """A rich progress bar over episodes: recent return, success rate, epsilon, speed."""

    def __init__(
        self, total_episodes: int, episodes: int, enabled: bool, *, survive: bool = False
    ) -> None:
        """``survive``: the task's success is surviving the step cap (obstacle avoidance), so
        the bar counts episodes that ended without a collision as ``surv100``."""
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.enabled = enabled
        self.bar = Progress(
            TextColumn("[bold]episodes"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("ret10 {task.fields[ret10]}  eps {task.fields[eps]}  {task.fields[ups]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            disable=not enabled,
        )
        self.task = self.bar.add_task(
            "train", total=total_episodes, completed=episodes, ret10="-", eps="-", ups="-"
        )
        self.last_draw = 0.0
        self.survive = survive
        # off a terminal (a log file, CI) rich draws nothing live: print a line instead
        self.lines = enabled and not self.bar.console.is_terminal
        self.total = total_episodes

    def __enter__(self) -> ProgressBar:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.__exit__(*exc)  # type: ignore[arg-type]

    def show(
        self,
        episodes: int,
        returns: Iterable[float],
        outcomes: Iterable[str],
        epsilon: float,
        rates: tuple[float, float],
    ) -> None:
        """Redraw at most every 0.25 s."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last_draw <= (LOG_EVERY_S if self.lines else 0.25):
            return
        self.last_draw = now
        r10 = list(returns)[-10:]
        outs = [o for o in outcomes if o]
        if self.survive:
            succ = f" surv100 {1 - outs.count('collision') / len(outs):.0%}" if outs else ""
        else:
            succ = f" succ100 {outs.count('success') / len(outs):.0%}" if outs else ""
        if self.lines:
            ret = f"{np.mean(r10):.2f}" if r10 else "-"
            print(
                f"train: episodes {episodes}/{self.total} ret10 {ret}{succ} eps {epsilon:.3f}"
                f" {rates[0]:.0f} upd/s {rates[1]:.0f} steps/s",
                file=sys.stderr,
                flush=True,
            )
            return
        self.bar.update(
            self.task,
            completed=episodes,
            ret10=(f"{np.mean(r10):.2f}" if r10 else "-") + succ,
            eps=f"{epsilon:.3f}",
            ups=f"{rates[0]:.0f} upd/s {rates[1]:.0f} steps/s",
        )

    def done(self, episodes: int) -> None:
        self.bar.update(self.task, completed=episodes)


# -- run metadata ---------------------------------------------------------------------------


def git_commit(where: Path | None = None) -> str | None:
    """``git rev-parse HEAD`` of the source tree (``where``: default this package), with
    ``+dirty`` if tracked files there differ from it; None where unavailable."""
    cwd = where or Path(__file__).resolve().parents[1]

    def git(*args: str) -> subprocess.CompletedProcess[str] | None:
        try:
            return subprocess.run(
                ["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5, check=False
            )
        except (OSError, subprocess.SubprocessError):
            return None

    out = git("rev-parse", "HEAD")
    sha = out.stdout.strip() if out is not None and out.returncode == 0 else ""
    if not sha:
        return None
    changed = git("diff", "--quiet", "HEAD", "--", ".")  # a result of edited code says so
    return f"{sha}+dirty" if changed is not None and changed.returncode == 1 else sha


def versions() -> dict[str, str]:
    """Python and library versions recorded in config.json."""
    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
    }
