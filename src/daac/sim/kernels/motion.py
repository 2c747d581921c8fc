"""Diff-drive motion: the exact pose after holding one action for one period."""

from __future__ import annotations

import math

import numba as nb

from daac.sim.kernels.state import JIT


@nb.njit(**JIT)
def integrate_arc(
    x: float, y: float, yaw: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact pose after holding (v, w) for dt seconds (a circular arc, or a line if w = 0)."""
    if abs(w) < 1e-12:
        nx = x + v * dt * math.cos(yaw)
        ny = y + v * dt * math.sin(yaw)
        nyaw = yaw
    else:
        nyaw = yaw + w * dt
        # the chord 2 r sin(w dt / 2) along the mid-arc heading: no cancellation as w -> 0
        half = 0.5 * w * dt
        chord = 2.0 * (v / w) * math.sin(half)
        nx = x + chord * math.cos(yaw + half)
        ny = y + chord * math.sin(yaw + half)
    nyaw = math.atan2(math.sin(nyaw), math.cos(nyaw))
    if nyaw == -math.pi:  # atan2's range is [-pi, pi]; headings live in (-pi, pi]
        nyaw = math.pi
    return nx, ny, nyaw
