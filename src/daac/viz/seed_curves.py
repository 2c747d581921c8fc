"""Learning curves over seeds: the mean of several runs' curves and a 95% band.

Each run's returns are smoothed with the trailing moving average of
``daac.viz.curves``, put on one x grid (episode, env step or wall second) by linear
interpolation over the range every run covers, then averaged. The band is the 95%
Student-t interval of the mean over the runs (``daac.stats``); faint lines
show each run.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from daac._io import atomic_path
from daac.errors import DaacInputError
from daac.stats import t975
from daac.viz.curves import moving_average, read_returns

XAxis = Literal["episode", "env_steps", "wall_time"]
X_LABELS = {"episode": "episode", "env_steps": "env steps", "wall_time": "wall time (s)"}


def read_curve(run_dir: str | Path, x: XAxis) -> tuple[np.ndarray, np.ndarray]:
    """(x, return) per finished episode from ``run_dir/episodes.csv`` (the checks of
    :func:`daac.viz.curves.read_returns`: a file for a folder, NaN, a missing column)."""
    return read_returns(run_dir, x)


def _distinct(run_dirs: Sequence[str | Path]) -> None:
    """Refuse a run given twice: the band would count one seed as two (narrower, and
    the mean weighted towards it) without a word."""
    seen: dict[Path, str | Path] = {}
    for run in run_dirs:
        key = Path(run).resolve()
        if key in seen:
            raise DaacInputError(
                f"given twice (also as {seen[key]})",
                file=run,
                field="runs",
                expected="distinct run folders: a band over seeds counts each run once",
            )
        seen[key] = run


def mean_band(
    curves: Sequence[tuple[np.ndarray, np.ndarray]], points: int = 200
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(grid, mean, lo, hi) of the curves on a common grid over the x range all cover."""
    if len(curves) < 2:
        raise ValueError("a band needs at least two runs")
    start = max(float(c[0][0]) for c in curves)
    stop = min(float(c[0][-1]) for c in curves)
    if not stop > start:
        raise ValueError("the runs' x ranges do not overlap")
    grid = np.linspace(start, stop, points)
    ys = np.stack([np.interp(grid, cx, cy) for cx, cy in curves])
    mean = ys.mean(axis=0)
    half = t975(len(curves) - 1) * ys.std(axis=0, ddof=1) / np.sqrt(len(curves))
    return grid, mean, mean - half, mean + half


def plot_seed_curves(
    run_dirs: Sequence[str | Path],
    out_png: str | Path,
    *,
    window: int = 10,
    x: XAxis = "episode",
    title: str | None = None,
) -> Path:
    """Mean return (``window``-episode moving average) over ``run_dirs`` with its 95% band.

    Raises:
        DaacInputError: fewer than two runs, a run given twice, a missing, empty or
            non-finite episodes.csv, or runs whose x ranges do not overlap.
    """
    if len(run_dirs) < 2:
        raise DaacInputError("a band over seeds needs at least two runs", field="runs")
    _distinct(run_dirs)
    curves = []
    for run in run_dirs:
        xs, ys = read_curve(run, x)
        if len(xs) < 2:
            raise DaacInputError(
                "fewer than two finished episodes", file=Path(run) / "episodes.csv"
            )
        curves.append((xs, moving_average(ys, window)))
    try:
        grid, mean, lo, hi = mean_band(curves)
    except ValueError as exc:
        raise DaacInputError(str(exc), field="runs") from None
    fig = Figure(figsize=(7.0, 4.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for cx, cy in curves:
        ax.plot(cx, cy, color="tab:blue", alpha=0.2, linewidth=0.7)
    ax.fill_between(
        grid,
        lo,
        hi,
        color="tab:red",
        alpha=0.25,
        label=f"95% interval of the mean ({len(curves)} runs)",
    )
    ax.plot(grid, mean, color="tab:red", linewidth=1.8, label=f"mean (moving average {window})")
    ax.set_xlabel(X_LABELS[x])
    ax.set_ylabel("total reward")
    ax.set_title(title or f"{len(curves)} runs: " + ", ".join(Path(r).name for r in run_dirs))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp)
    return Path(out_png)
