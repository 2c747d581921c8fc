"""Draw every built-in scenario (one example episode each) into docs/img/scenario-NAME.png.

python docs/scripts/scenario_pictures.py [NAME ...]   (default: every scenario)

Obstacles that are not on the planner's map (``unmapped``) are drawn in orange.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from daac.envs.render import draw_goals, draw_robot, draw_world, frame_limits
from daac.sim.builtin import load_scenario, scenario_names
from daac.viz.unmapped import draw_unmapped

OUT = Path(__file__).resolve().parents[1] / "img"


def draw(name: str, seed: int = 0) -> Path:
    sc = load_scenario(name)
    ep = sc.episode(0, np.random.default_rng(seed))
    fig = Figure(figsize=(4.2, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.08, 0.08, 0.88, 0.84))
    draw_world(ax, ep.world)
    if ep.known_world is not None:  # what the planner's map does not show, in orange
        unmapped = draw_unmapped(ax, ep.world.obstacles[len(ep.known_world.obstacles) :])
        if unmapped:  # and a legend saying what orange means
            ax.legend(handles=unmapped, loc="upper right", fontsize=7, framealpha=0.85)
    pts = np.array([ep.start[:2], *ep.goals]).reshape(-1, 2)
    x0, y0, x1, y1 = frame_limits(ep.world, pts, sc.bounds_hint)
    if not ep.world.obstacles and ep.world.bounds is None and ep.world.grid is None:
        x0, y0, x1, y1 = -5.5, -5.5, 5.5, 5.5  # goal-training: the 10 x 10 m goal square
        ax.plot([-5, 5, 5, -5, -5], [-5, -5, 5, 5, -5], ls="--", color="0.6", lw=1)
    if ep.world.bounds is None and len(ep.world.segments) and ep.world.grid is None:
        segs = ep.world.segments
        x0, x1 = min(x0, segs[:, [0, 2]].min() - 0.5), max(x1, segs[:, [0, 2]].max() + 0.5)
        y0, y1 = min(y0, segs[:, [1, 3]].min() - 0.5), max(y1, segs[:, [1, 3]].max() + 0.5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(alpha=0.2)
    if ep.goals:
        draw_goals(ax, np.asarray(ep.goals))
    draw_robot(ax, np.asarray(ep.start), sc.robot.radius)
    ax.set_title(name, fontsize=10)
    ax.tick_params(labelsize=7)
    out = OUT / f"scenario-{name}.png"
    fig.savefig(out)
    return out


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    for n in sys.argv[1:] or scenario_names():
        print(draw(n))
