"""Trajectory pictures of recorded episodes (Fig. 8: DAAC vs QD; Fig. 9: three goals).

The world is rebuilt from the trace's geometry (and its occupancy map from
the map file it came from) and drawn with :func:`daac.envs.render.draw_world`;
obstacles the planner's map did not show are drawn over it in orange, and the
legend then says what orange means.
A trajectory whose trace has ``lam`` (composed policies) is coloured by the
Avoidance network's weight lambda on a log scale (lambda = 0, within D_g of
the goal, is drawn at 1e-3); ``color_by`` names another policy array (``v_o``,
...) to colour by on a linear scale instead, labelled with its name; others are
plain lines, one colour per policy.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import groupby
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from daac.envs.render import draw_goals, draw_world, frame_limits
from daac.errors import DaacInputError
from daac.records import Trace
from daac.viz._common import (
    LAM_CEIL,
    LAM_FLOOR,
    as_traces,
    clip_lambda,
    new_figure,
    outcome_label,
    save_figure,
)
from daac.viz.unmapped import draw_unmapped

_STYLES = ("-", "--", ":", "-.")
_COLORS = ("#264653", "#e76f51", "#6a4c93", "#2a9d8f", "#e9c46a", "#8d99ae")
_END_MARK = {"success": "*", "collision": "X", "timeout": "s"}
_LAST = "last."  # a policy array's name in a trace file
_NOT_FINITE = "0.6"  # grey: a step whose colouring value is NaN or inf (linear scales)


def plot_trajectories(
    traces: Any,
    out_png: str | Path,
    title: str | None = None,
    color_by: str | None = "lam",
) -> Path:
    """Draw one or more recorded episodes of one world to ``out_png``.

    Args:
        traces: Trace(s) or EpisodeResult(s) recorded with ``record=True``; the
            first one's world and goals are drawn.
        out_png: output PNG path (written atomically).
        title: figure title (default: the scenario name).
        color_by: the policy array that colours a trajectory when a trace has it
            (one value a decision, see :func:`check_color`): ``lam`` on a log
            scale, any other linearly; None draws every trajectory as a plain line.
    """
    return save_figure(trajectory_figure(traces, title, color_by), out_png)


def trajectory_figure(
    traces: Any, title: str | None = None, color_by: str | None = "lam"
) -> Figure:
    """The figure :func:`plot_trajectories` saves (same arguments, but the file)."""
    trs = as_traces(traces)
    first = trs[0]
    world = first.world.to_world()
    fig = new_figure(6.4, 5.6)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    draw_world(ax, world)
    unmapped = draw_unmapped(ax, first.world.unmapped_obstacles())
    draw_goals(ax, first.goals, None, first.c_reach)

    check_color(trs, color_by)
    coloured = [t for t in trs if color_by and color_by in t.policy_data]
    norm: Normalize | None = None
    label = ""
    if coloured and color_by is not None:
        vals = np.concatenate([_color_values(t, color_by) for t in coloured])
        norm = _color_norm(vals, log=color_by == "lam")
        label = _color_label(color_by, vals)
    cmap = colormaps["viridis"].with_extremes(bad=_NOT_FINITE)

    handles: list[Artist] = []
    mappable = None
    for k, tr in enumerate(trs):
        xy = tr.pose[:, :2]
        style = _STYLES[k % len(_STYLES)]
        color = _COLORS[k % len(_COLORS)]
        if norm is not None and color_by in tr.policy_data and len(xy) > 1:
            segs = np.stack([xy[:-1], xy[1:]], axis=1)
            lc = LineCollection(list(segs), cmap=cmap, norm=norm, linewidths=2.2, linestyles=style)
            lc.set_array(np.ma.masked_invalid(_color_values(tr, color_by)))  # NaN, inf: grey
            lc.set_zorder(5)
            ax.add_collection(lc)
            mappable = lc
            handles.append(Line2D([], [], color="0.3", ls=style, lw=2, label=outcome_label(tr)))
        else:
            ax.plot(xy[:, 0], xy[:, 1], color=color, ls=style, lw=1.8, zorder=5)
            handles.append(Line2D([], [], color=color, ls=style, lw=2, label=outcome_label(tr)))
        end = _END_MARK.get(tr.outcome, "o")
        ax.plot(*xy[-1], marker=end, color="k", ms=8, zorder=7, ls="none")

    x, y, yaw = first.pose[0]
    r = first.radius
    ax.plot(x, y, marker="o", ms=9, mfc="white", mec="k", zorder=8, ls="none")
    ax.annotate(
        "",
        xy=(x + 3 * r * np.cos(yaw), y + 3 * r * np.sin(yaw)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "->", "lw": 1.5},
        zorder=8,
    )
    handles = _grouped(handles)  # one entry per outcome, then the start's
    handles.append(
        Line2D([], [], marker="o", mfc="white", mec="k", ls="none", label="start (heading)")
    )
    handles += unmapped  # what orange means, when the map lacks any obstacle

    pts = np.vstack([t.pose[:, :2] for t in trs] + [first.goals.reshape(-1, 2)])
    x0, y0, x1, y1 = frame_limits(world, pts, None)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title if title is not None else (first.scenario or "trajectories"))
    if mappable is not None:
        cb = fig.colorbar(mappable, ax=ax, fraction=0.046, pad=0.04)
        cb.set_label(label)
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig


def _grouped(handles: list[Artist]) -> list[Artist]:
    """One legend entry per run of equal labels, "label x N" in the run's first style: ten
    noise seeds of one outcome are one line of the legend, not ten that cover the plot."""
    out: list[Artist] = []
    for label, run in groupby(handles, key=lambda h: h.get_label()):
        first, *rest = run
        if rest:
            first.set_label(f"{label} x {1 + len(rest)}")
        out.append(first)
    return out


def trajectory_labels(traces: Sequence[Any]) -> list[str]:
    """The legend labels :func:`plot_trajectories` would use."""
    return [outcome_label(t) for t in as_traces(list(traces))]


def check_color(traces: Any, name: str | None, files: Sequence[Any] = ()) -> None:
    """One DaacInputError unless every trace's array ``name`` (where a trace has it)
    holds one real value a decision, and, but for ``lam``, a finite one for a linear
    scale to span. A (T, K) array such as ``q`` holds one value an action: no single
    colour a step. ``traces`` as :func:`plot_trajectories` takes them; ``files`` name
    them in the error, in order."""
    if name is None:
        return
    trs = as_traces(traces)
    held = [(k, t.policy_data[name]) for k, t in enumerate(trs) if name in t.policy_data]
    for k, v in held:
        if np.ndim(v) != 1 or np.asarray(v).dtype.kind not in "biuf":
            ones = [n for n, a in trs[k].policy_data.items() if np.ndim(a) == 1 and n != name]
            raise DaacInputError(
                f"shape {np.shape(v)}" if np.ndim(v) != 1 else f"{np.asarray(v).dtype} values",
                file=files[k] if k < len(files) else None,
                field=_LAST + name,
                expected="one real value a decision to colour a step by: "
                + ", ".join([*sorted(ones), "none"]),
            )
    if name != "lam" and held and not any(np.isfinite(v).any() for _, v in held):
        raise DaacInputError(
            "holds no finite value",
            file=files[held[0][0]] if len(held) == 1 and files else None,
            field=_LAST + name,
            expected="a finite value to colour by",
        )


def _color_values(tr: Trace, name: str) -> np.ndarray:
    """The float values a step of ``tr`` is coloured by: ``lam`` clipped to the log
    scale's range (0 -> LAM_FLOOR, inf -> LAM_CEIL), any other array as recorded."""
    if name == "lam":
        return clip_lambda(tr[name])
    return np.asarray(tr[name], dtype=np.float64)


def _color_norm(vals: np.ndarray, *, log: bool) -> Normalize:
    """The colour scale over ``vals``: lambda's log scale, or a linear one over the
    finite values; a near-constant range is widened so it stays readable."""
    if log:
        lo, hi = float(vals.min()), float(vals.max())
        if hi / lo < 10.0:
            lo, hi = max(LAM_FLOOR, lo / 3.16), min(LAM_CEIL, hi * 3.16)
        return LogNorm(vmin=lo, vmax=hi)
    fin = vals[np.isfinite(vals)]
    lo, hi = float(fin.min()), float(fin.max())
    if hi - lo < 1e-12 * max(1.0, abs(lo)):
        lo, hi = lo - 0.5, hi + 0.5
    return Normalize(vmin=lo, vmax=hi)


def _color_label(name: str, vals: np.ndarray) -> str:
    """The colour bar's label: lambda's words, or the array's name (and what grey means)."""
    if name == "lam":
        return "lambda (danger)"
    return name + (" (grey: NaN or inf)" if not np.isfinite(vals).all() else "")
