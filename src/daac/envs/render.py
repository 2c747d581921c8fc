"""Matplotlib drawing of worlds, robots, scans and goals; the envs' render().

The drawing functions here are the one place that knows how a world looks;
``daac.viz`` reuses them for trajectory pictures and animations.
"""

from __future__ import annotations

from typing import Any

import matplotlib.patches as mpatches
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from daac.sim.world import Circle, World

OBSTACLE = "#4a4a4a"
GOAL = "#2a9d8f"
ROBOT = "#e76f51"
RAY = "#f4a261"


def draw_world(ax: Axes, world: World) -> None:
    """Obstacles (filled where they are shapes, lines where they are bare edges) and map cells."""
    if world.grid is not None:
        g = world.grid
        x0, y0 = g.origin[0], g.origin[1]
        h, w = g.occupied.shape
        ax.imshow(
            np.where(g.occupied, 0.3, 1.0),
            origin="lower",
            cmap="gray",
            vmin=0,
            vmax=1,
            extent=(x0, x0 + w * g.resolution, y0, y0 + h * g.resolution),
            interpolation="nearest",
            zorder=0,
        )
    shapes = [o for o in world.obstacles if not isinstance(o, Circle)]
    for o in world.obstacles:
        if isinstance(o, Circle):
            ax.add_patch(mpatches.Circle(o.center, o.radius, color=OBSTACLE, zorder=2))
    for o in shapes:
        ax.add_patch(mpatches.Polygon(o.vertices(), closed=True, color=OBSTACLE, zorder=2))
    if world.edges:  # bare edges, beside any shapes (a map crop with clutter on it)
        segs = np.asarray(world.edges, dtype=np.float64).reshape(-1, 4)
        ax.plot(segs[:, [0, 2]].T, segs[:, [1, 3]].T, color=OBSTACLE, lw=2.5, zorder=2)
    if world.bounds is not None:
        x0, y0, x1, y1 = world.bounds
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color=OBSTACLE, lw=2.5, zorder=2)


def draw_robot(ax: Axes, pose: np.ndarray, radius: float, color: str = ROBOT) -> None:
    """The robot disc and a heading tick."""
    x, y, yaw = pose
    ax.add_patch(mpatches.Circle((x, y), radius, fc=color, ec="k", lw=0.8, alpha=0.9, zorder=5))
    ax.plot(
        [x, x + 1.6 * radius * np.cos(yaw)],
        [y, y + 1.6 * radius * np.sin(yaw)],
        color="k",
        lw=1.5,
        zorder=6,
    )


def draw_scan(
    ax: Axes, pose: np.ndarray, scan: np.ndarray, angles: np.ndarray, range_max: float
) -> None:
    """Lidar rays from the robot centre to each return (faint where there is none)."""
    x, y, yaw = pose
    a = yaw + angles
    ex, ey = x + scan * np.cos(a), y + scan * np.sin(a)
    hit = scan < range_max - 1e-9
    for sel, alpha in ((hit, 0.45), (~hit, 0.12)):
        if sel.any():
            segs = np.zeros((int(sel.sum()), 2, 2))
            segs[:, 0] = (x, y)
            segs[:, 1, 0], segs[:, 1, 1] = ex[sel], ey[sel]
            ax.add_collection(
                LineCollection(list(segs), colors=RAY, linewidths=0.6, alpha=alpha, zorder=3)
            )
    ax.scatter(ex[hit], ey[hit], s=3, color="#d62828", zorder=4)


def draw_goals(
    ax: Axes, goals: np.ndarray, current: int | None = None, c_reach: float = 0.3
) -> None:
    """Goals as numbered reach circles; the current one filled."""
    for k, (gx, gy) in enumerate(np.asarray(goals).reshape(-1, 2)):
        filled = current is not None and k == current
        ax.add_patch(
            mpatches.Circle(
                (gx, gy),
                c_reach,
                fc=GOAL if filled else "none",
                ec=GOAL,
                lw=1.5,
                alpha=0.8,
                zorder=4,
            )
        )
        ax.annotate(
            str(k + 1),
            (gx, gy),
            ha="center",
            va="center",
            fontsize=8,
            zorder=7,
            color="white" if filled else GOAL,
        )


def frame_limits(
    world: World, extra: np.ndarray, hint: tuple | None, pad: float = 0.5
) -> tuple[float, float, float, float]:
    """A view rectangle: the scenario's hint, else the world extent and extra points."""
    if hint is not None:
        return hint
    x0, y0, x1, y1 = world.extent()
    if len(extra):
        x0, y0 = min(x0, extra[:, 0].min()), min(y0, extra[:, 1].min())
        x1, y1 = max(x1, extra[:, 0].max()), max(y1, extra[:, 1].max())
    return (x0 - pad, y0 - pad, x1 + pad, y1 + pad)


class Renderer:
    """Draws one slot of a TaskCore to an RGB array (and a window in human mode)."""

    def __init__(self, scenario: Any, human: bool = False, size_in: float = 5.0) -> None:
        self.scenario = scenario
        self.human = human
        if human:
            import matplotlib.pyplot as plt

            plt.ion()
            self.fig = plt.figure(figsize=(size_in, size_in))
        else:
            self.fig = Figure(figsize=(size_in, size_in), dpi=100)
            FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.02, 0.02, 0.96, 0.96))

    def draw(self, core: Any, i: int, trail: np.ndarray) -> np.ndarray:
        sim = core.sim
        world = sim.world(i)
        ax = self.ax
        ax.clear()
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        draw_world(ax, world)
        ngoals = int(core.goal_count[i])
        goals = core.goals[i, :ngoals]
        pts = np.vstack([trail[:, :2], goals]) if len(goals) else trail[:, :2]
        x0, y0, x1, y1 = frame_limits(world, pts, self.scenario.bounds_hint)
        if world.bounds is None and world.grid is None and not world.obstacles:
            cx, cy = sim.pose[i, 0], sim.pose[i, 1]
            half = max(3.0, np.abs(pts - [cx, cy]).max() + 0.5)
            x0, y0, x1, y1 = cx - half, cy - half, cx + half, cy + half
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        if len(trail) > 1:
            ax.plot(trail[:, 0], trail[:, 1], color=ROBOT, lw=1.2, alpha=0.8, zorder=4)
        draw_scan(ax, sim.pose[i], sim.scan[i], sim.angles, sim.lidar.range_max)
        if ngoals:
            draw_goals(ax, goals, int(core.goal_index[i]), core.task.c_reach)
        draw_robot(ax, sim.pose[i], sim.robot.radius)
        ax.set_title(f"{self.scenario.name}  step {int(core.steps[i])}", fontsize=9)
        self.fig.canvas.draw()
        if self.human:
            self.fig.canvas.flush_events()
        buf = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]  # Agg canvases
        return buf[..., :3].copy()

    def close(self) -> None:
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.fig)
        self.fig = None  # type: ignore[assignment]
