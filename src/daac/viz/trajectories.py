"""Trajectory pictures of recorded episodes (Fig. 8: DAAC vs QD; Fig. 9: three goals).

The world is rebuilt from the trace's geometry (and its occupancy map from
the map file it came from) and drawn with :func:`daac.envs.render.draw_world`;
obstacles the planner's map did not show are drawn over it in orange, and the
legend then says what orange means.
A trajectory whose trace has ``lam`` (composed policies) is coloured by the
Avoidance network's weight lambda on a log scale (lambda = 0, within D_g of
the goal, is drawn at 1e-3); others are plain lines, one colour per policy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from daac.envs.render import draw_goals, draw_world, frame_limits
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
        color_by: the policy array that colours a trajectory (log scale) when a
            trace has it; None draws every trajectory as a plain line.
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

    coloured = [t for t in trs if color_by and color_by in t.policy_data]
    norm = None
    if coloured:
        vals = np.concatenate([clip_lambda(t[color_by]).ravel() for t in coloured])  # type: ignore[index]
        lo, hi = float(vals.min()), float(vals.max())
        if hi / lo < 10.0:  # a near-constant lambda still gets a readable scale
            lo, hi = max(LAM_FLOOR, lo / 3.16), min(LAM_CEIL, hi * 3.16)
        norm = LogNorm(vmin=lo, vmax=hi)

    handles: list[Artist] = []
    mappable = None
    for k, tr in enumerate(trs):
        xy = tr.pose[:, :2]
        style = _STYLES[k % len(_STYLES)]
        color = _COLORS[k % len(_COLORS)]
        if norm is not None and color_by in tr.policy_data and len(xy) > 1:
            segs = np.stack([xy[:-1], xy[1:]], axis=1)
            lam = clip_lambda(tr[color_by]).reshape(len(segs), -1)[:, 0]  # type: ignore[index]
            lc = LineCollection(
                list(segs), cmap="viridis", norm=norm, linewidths=2.2, linestyles=style
            )
            lc.set_array(lam)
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
        cb.set_label("lambda (danger)")
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig


def trajectory_labels(traces: Sequence[Any]) -> list[str]:
    """The legend labels :func:`plot_trajectories` would use."""
    return [outcome_label(t) for t in as_traces(list(traces))]
