"""Obstacles the planner's map does not show (``Episode.known_world``), drawn in orange
over the world, in trace pictures (``daac render``, the bench's traces/SUITE.png) and
docs/scripts/scenario_pictures.py alike, with a legend entry saying what orange means
(only when there are any)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.patches as mpatches

from daac.sim.world import Circle, Obstacle

UNMAPPED = "tab:orange"
UNMAPPED_LABEL = "unmapped obstacle"
"""The legend's words for :data:`UNMAPPED`: an obstacle the planner's map lacks."""


def draw_unmapped(ax: Any, obstacles: Sequence[Obstacle]) -> list[mpatches.Patch]:
    """Draw ``obstacles`` (the unmapped ones) over the world in :data:`UNMAPPED`; return
    the legend handles that say so: one orange patch labelled :data:`UNMAPPED_LABEL`,
    or none when there are no such obstacles."""
    for o in obstacles:
        if isinstance(o, Circle):
            ax.add_patch(mpatches.Circle(o.center, o.radius, color=UNMAPPED, zorder=3))
        else:
            ax.add_patch(mpatches.Polygon(o.vertices(), closed=True, color=UNMAPPED, zorder=3))
    return [mpatches.Patch(color=UNMAPPED, label=UNMAPPED_LABEL)] if len(obstacles) else []
