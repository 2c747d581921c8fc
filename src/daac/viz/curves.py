"""Learning curves like the paper's Figs. 6 and 7, drawn from a run's episodes.csv.

Raw return per training episode plus its moving average (window 10, as in
sec. 4.1). Uses matplotlib's object API with the Agg canvas: no pyplot, no
global backend switch, never a window.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from daac._io import atomic_path
from daac.errors import DaacInputError


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), same length."""
    values = np.asarray(values, dtype=np.float64)
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise DaacInputError(f"got {window!r}", field="window", expected="a whole number >= 1")
    if values.size == 0:
        return values
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, values.size + 1)
    lo = np.maximum(idx - window, 0)
    return (csum[idx] - csum[lo]) / (idx - lo)


def read_returns(run_dir: str | Path, x: str = "episode") -> tuple[np.ndarray, np.ndarray]:
    """(x, return) of each finished episode in ``run_dir/episodes.csv``: the episode
    number, or another column of it (``env_steps``, ``wall_time``) as the x axis.

    Raises:
        DaacInputError: the file is missing or unreadable, lacks the x/return columns,
            holds no finished episode, or a number that is not finite.
    """
    path = Path(run_dir) / "episodes.csv"
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            columns = set(reader.fieldnames or ())
    except FileNotFoundError:
        raise DaacInputError("missing episode log", file=path) from None
    except NotADirectoryError:
        raise DaacInputError(
            "is a file, not a run folder", file=run_dir, expected="a folder from daac train"
        ) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DaacInputError(f"cannot read the episode log: {exc}", file=path) from None
    if not {x, "return"} <= columns:
        raise DaacInputError(
            f"no '{x}'/'return' columns", file=path, expected="episodes.csv from daac train"
        )
    try:
        xs = np.asarray([float(r[x]) for r in rows if r.get("return")])
        returns = np.asarray([float(r["return"]) for r in rows if r.get("return")])
    except (ValueError, TypeError) as exc:
        raise DaacInputError(f"unreadable number: {exc}", file=path) from None
    if xs.size == 0:
        raise DaacInputError(
            "no episodes logged yet", file=path, expected="at least one finished episode"
        )
    if not (np.isfinite(xs).all() and np.isfinite(returns).all()):
        raise DaacInputError(f"NaN or infinite {x}/return values", file=path)
    return xs, returns


def plot_curves(
    run_dir: str | Path,
    out_png: str | Path,
    window: int = 10,
    *,
    title: str | None = None,
    reference: tuple[float, float] | None = None,
) -> Path:
    """Draw return vs episode (raw and ``window``-episode moving average) into ``out_png``.

    ``reference`` = (return, episode): the level the paper reports and from when
    (Fig. 6: ~16 after ~1,500 episodes; Fig. 7: ~10 after ~2,000), drawn dashed.
    """
    episodes, returns = read_returns(run_dir)
    fig = Figure(figsize=(7.0, 4.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(episodes, returns, color="tab:blue", alpha=0.35, linewidth=0.8, label="return")
    ax.plot(
        episodes,
        moving_average(returns, window),
        color="tab:red",
        linewidth=1.6,
        label=f"moving average ({window})",
    )
    if reference is not None:
        level, start = reference
        ax.axhline(
            level,
            color="k",
            linestyle="--",
            linewidth=1.0,
            label=f"paper: ~{level:g} after ~{start:g} episodes",
        )
        ax.axvline(start, color="k", linestyle=":", linewidth=0.8)
    ax.set_xlabel("episode")
    ax.set_ylabel("total reward")
    ax.set_title(title or Path(run_dir).name)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    out = Path(out_png)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp)
    return out
