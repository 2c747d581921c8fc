"""Animated GIF of one recorded episode: world, trail, robot, lidar rays and goals.

Frames come from the trace alone (no re-simulation). Long episodes are
subsampled to at most ``max_frames`` evenly spaced frames, always keeping
the first and the last. Drawn on the Agg canvas and written with
matplotlib's Pillow writer, atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from daac._io import atomic_path
from daac.envs.render import ROBOT, draw_goals, draw_robot, draw_scan, draw_world, frame_limits
from daac.records import Trace
from daac.viz._common import as_trace, new_figure
from daac.viz.unmapped import draw_unmapped


def frame_indices(num_poses: int, max_frames: int) -> np.ndarray:
    """Up to ``max_frames`` evenly spaced pose rows out of ``num_poses`` (first and last kept)."""
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    if num_poses <= max_frames:
        return np.arange(num_poses)
    if max_frames == 1:
        return np.array([num_poses - 1])
    return np.unique(np.linspace(0, num_poses - 1, max_frames).round().astype(np.int64))


def gif_background(tr: Trace, size_in: float = 5.0) -> tuple[Figure, Axes]:
    """The figure every frame of :func:`save_gif` is drawn on: the world, the obstacles
    the planner's map lacks in orange and then a legend saying so, the frame's limits."""
    world = tr.world.to_world()
    fig = new_figure(size_in, size_in, dpi=80)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.92))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    draw_world(ax, world)
    unmapped = draw_unmapped(ax, tr.world.unmapped_obstacles())
    if unmapped:
        ax.legend(handles=unmapped, loc="upper right", fontsize=7, framealpha=0.85)
    pts = np.vstack([tr.pose[:, :2], tr.goals.reshape(-1, 2)])
    x0, y0, x1, y1 = frame_limits(world, pts, None)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    return fig, ax


def save_gif(
    trace: Any, out_gif: str | Path, fps: int = 10, max_frames: int = 200, size_in: float = 5.0
) -> Path:
    """Write an animation of ``trace`` (a Trace or recorded EpisodeResult) to ``out_gif``."""
    tr = as_trace(trace)
    if fps < 1:
        raise ValueError(f"fps must be >= 1, got {fps}")
    fig, ax = gif_background(tr, size_in)
    static = set(ax.get_children())
    title = ax.set_title("", fontsize=9)

    out = Path(out_gif)
    writer = PillowWriter(fps=fps)
    with atomic_path(out, suffix=".gif") as tmp, writer.saving(fig, str(tmp), dpi=80):
        for f in frame_indices(len(tr.pose), max_frames):
            for artist in set(ax.get_children()) - static:
                if artist is not title:
                    artist.remove()
            trail = tr.pose[: f + 1]
            ax.plot(trail[:, 0], trail[:, 1], color=ROBOT, lw=1.2, alpha=0.8, zorder=4)
            draw_scan(
                ax, tr.pose[f], np.asarray(tr.scan[f], dtype=np.float64), tr.angles, tr.range_max
            )
            if len(tr.goals):
                current = min(int(tr.goal_index[f]), len(tr.goals) - 1)
                draw_goals(ax, tr.goals, current, tr.c_reach)
            draw_robot(ax, tr.pose[f], tr.radius)
            title.set_text(
                f"{tr.scenario}  {tr.policy}  t = {f * tr.dt:.1f} s"
                + (f"  ({tr.outcome})" if f == len(tr.pose) - 1 else "")
            )
            writer.grab_frame()
    return out
