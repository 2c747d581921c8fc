"""Shared test helper: obstacles as exact shapely geometries (the reference side)."""

from __future__ import annotations

import shapely
from shapely import affinity

from daac.sim.world import Box, Circle, Obstacle, Polygon, Wall


def shapely_shape(o: Obstacle) -> shapely.Geometry:
    """The obstacle built from its parameters with shapely's own tools (not World's
    vertices). A disc becomes its centre point: tests treat discs analytically."""
    if isinstance(o, Circle):
        return shapely.Point(o.center)
    if isinstance(o, Box):
        w, h = o.size
        g = affinity.rotate(shapely.box(-w / 2, -h / 2, w / 2, h / 2), o.yaw, (0, 0), True)
        return affinity.translate(g, *o.center)
    if isinstance(o, Polygon):
        return shapely.Polygon(o.points)
    if isinstance(o, Wall):
        return shapely.LineString([o.start, o.end]).buffer(o.thickness / 2, cap_style="flat")
    raise TypeError(o)
