"""Shared helpers of the trace pictures: inputs, the Agg figure, atomic saving."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from daac._io import atomic_path
from daac.errors import DaacInputError
from daac.records import Trace

LAM_FLOOR = 1e-3  # lambda = 0 (close to the goal) is drawn at this value on log axes
LAM_CEIL = 1e3  # lambda = inf (avoid-only) is drawn at this value


def as_trace(item: Any) -> Trace:
    """A Trace from a Trace or an EpisodeResult recorded with ``record=True``."""
    if isinstance(item, Trace):
        return item
    tr = getattr(item, "trace", None)
    if isinstance(tr, Trace):
        return tr
    raise ValueError(
        "expected a Trace or an EpisodeResult with a trace (run with record=True), "
        f"got {type(item).__name__}"
    )


def as_traces(items: Any) -> list[Trace]:
    """One or many traces as a non-empty list."""
    seq: Sequence[Any] = [items] if not isinstance(items, (list, tuple)) else items
    out = [as_trace(t) for t in seq]
    if not out:
        raise ValueError("no traces to draw")
    return out


def distinct_stems(paths: Sequence[str | Path]) -> list[str]:
    """The file stems the pictures of the traces at ``paths`` are named after; one
    DaacInputError if two traces share one (the same file twice, or same-named files
    in two folders), whose pictures would overwrite each other."""
    seen: dict[str, Path] = {}
    for p in map(Path, paths):
        first = seen.setdefault(p.stem, p)
        if first is not p:
            twice = first.resolve() == p.resolve()
            raise DaacInputError(
                "given twice" if twice else f"named like {first}",
                file=p,
                field="traces",
                expected=f"traces of distinct file names: pictures are named after them"
                f" ({p.stem}-timeline.png, {p.stem}.gif)",
                hint=None if twice else "copy or link one of them under another name",
            )
    return list(seen)


def clip_lambda(lam: np.ndarray) -> np.ndarray:
    """Lambda values drawable on a log scale: 0 -> LAM_FLOOR, inf -> LAM_CEIL."""
    lam = np.nan_to_num(np.asarray(lam, dtype=np.float64), nan=LAM_CEIL, posinf=LAM_CEIL)
    return np.clip(lam, LAM_FLOOR, LAM_CEIL)


def new_figure(width: float, height: float, dpi: int = 100) -> Figure:
    """A figure on the Agg canvas (no pyplot, no window, no global backend)."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, out: str | Path, dpi: int = 150) -> Path:
    """Save ``fig`` as PNG atomically; returns the path."""
    out = Path(out)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return out


def outcome_label(tr: Trace) -> str:
    """``policy: outcome (k/n goals)`` for legends."""
    reached = int(tr.goal_index[-1]) if len(tr.goal_index) else 0
    name = tr.policy or "policy"
    return f"{name}: {tr.outcome or '?'} ({reached}/{len(tr.goals)} goals)"
