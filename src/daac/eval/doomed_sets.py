"""A set-based proof that a start is doomed, for the starts the exhaustive search cannot finish.

Two facts make sets of poses cheap to push forward exactly. With Table 1 (and
spin-stop) every turn ``w dt`` is a whole multiple of one quantum q (0.02 rad), so
the heading of any pose reached from a start is ``yaw0 + m q`` for an integer m;
and at a fixed heading an action moves every pose by the same displacement (the
arc depends on the heading only). So an axis-aligned box of positions with one
heading index moves to the same box shifted, and the boxes reached after k
decisions contain every pose any k-decision sequence reaches without colliding.

Each layer keeps, per (m, cell of ``eps`` metres holding the box centre), the
bounding box of what landed there; a box is dropped only when *every* point of it
collides (its centre's clearance plus its half-diagonal is within the robot
radius: clearance is 1-Lipschitz). When no box is left, no sequence survives:
the start is doomed, a proof. Any box that may reach the last goal, reaches the
horizon, or a layer over ``max_states`` ends the attempt with no answer; so does a
horizon long enough for two heading indices to share a cell key (``M_BITS``).
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

from daac.sim.config import RobotConfig
from daac.sim.kernels import CLEARANCE_CAP, WorldSlots, clearance_at, integrate_arc, world_slots
from daac.sim.kernels.state import JIT
from daac.sim.world import World

SLACK = 1e-9  # m added to each shifted box: the simulator's own float rounding


TURN_TOL = 1e-13  # rad: a turn this close to k * q is exact; over 40 steps << SLACK
M_BITS = 13  # bits of the heading index in a cell key (indices mod 2**13)


def heading_quanta(actions: np.ndarray, dt: float) -> tuple[float, np.ndarray] | None:
    """(q, k): each action's turn ``w dt`` is ``k[a] * q``; None if no such q (1e-13 rad).

    The tolerance is far below what moves a box by ``SLACK`` over a horizon: a
    heading off by ``t * tol`` after t steps shifts a step's arc by about that
    times the step length, so a looser one would make the shifted boxes unsound."""
    turns = actions[:, 1] * dt
    nz = np.abs(turns[np.abs(turns) > 1e-12])
    if nz.size == 0:
        return 1.0, np.zeros(len(turns), dtype=np.int64)
    for n in range(1, 13):
        q = float(nz.min()) / n
        k = np.round(turns / q)
        if np.all(np.abs(k * q - turns) < TURN_TOL):
            return q, k.astype(np.int64)
    return None


@nb.njit(**JIT)
def _prove(
    start: np.ndarray,
    acts: np.ndarray,
    kq: np.ndarray,
    q: float,
    dt: float,
    radius: float,
    world_t: tuple[np.ndarray, ...],
    goals: np.ndarray,
    c_reach: float,
    steps: int,
    eps: float,
    max_states: int,
) -> tuple[int, int]:
    """(1, layer) if every box is gone after ``layer`` decisions, else (0, layer reached)."""
    world = WorldSlots(*world_t)
    reach = CLEARANCE_CAP + radius
    na = acts.shape[0]
    boxes = np.empty((1, 4))  # x0, y0, x1, y1
    boxes[0, 0] = start[0]
    boxes[0, 1] = start[1]
    boxes[0, 2] = start[0]
    boxes[0, 3] = start[1]
    ms = np.zeros(1, dtype=np.int64)
    last = goals.shape[0] - 1
    for layer in range(steps):
        where = nb.typed.Dict.empty(key_type=nb.types.int64, value_type=nb.types.int64)
        cap = max(16, boxes.shape[0] * na)
        nbox = np.empty((cap, 4))
        nm = np.empty(cap, dtype=np.int64)
        n = 0
        for b in range(boxes.shape[0]):
            yaw = start[2] + ms[b] * q
            for a in range(na):
                ex, ey, _ = integrate_arc(0.0, 0.0, yaw, acts[a, 0], acts[a, 1], dt)
                x0 = boxes[b, 0] + ex - SLACK
                y0 = boxes[b, 1] + ey - SLACK
                x1 = boxes[b, 2] + ex + SLACK
                y1 = boxes[b, 3] + ey + SLACK
                cx = 0.5 * (x0 + x1)
                cy = 0.5 * (y0 + y1)
                half = 0.5 * math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
                if clearance_at(cx, cy, world, 0, reach) + half <= radius:
                    continue  # every pose in the box collides
                if layer + 1 >= steps:
                    return 0, layer + 1  # a box may survive to the horizon
                if last >= 0:  # a box that may reach a goal: no proof (goals end episodes)
                    for g in range(last + 1):
                        dx = max(x0 - goals[g, 0], 0.0, goals[g, 0] - x1)
                        dy = max(y0 - goals[g, 1], 0.0, goals[g, 1] - y1)
                        if math.sqrt(dx * dx + dy * dy) <= c_reach:
                            return 0, layer + 1
                m = ms[b] + kq[a]
                key = (
                    ((m & ((1 << M_BITS) - 1)) << 48)
                    | ((math.floor(cx / eps) & 0xFFFFFF) << 24)
                    | (math.floor(cy / eps) & 0xFFFFFF)
                )
                j = np.int64(-1)
                if key in where:
                    j = where[key]
                if j < 0:
                    where[key] = n
                    nbox[n, 0] = x0
                    nbox[n, 1] = y0
                    nbox[n, 2] = x1
                    nbox[n, 3] = y1
                    nm[n] = m
                    n += 1
                    if n > max_states:
                        return 0, layer + 1
                else:
                    nbox[j, 0] = min(nbox[j, 0], x0)
                    nbox[j, 1] = min(nbox[j, 1], y0)
                    nbox[j, 2] = max(nbox[j, 2], x1)
                    nbox[j, 3] = max(nbox[j, 3], y1)
        if n == 0:
            return 1, layer + 1
        boxes = nbox[:n].copy()
        ms = nm[:n].copy()
    return 0, steps


def prove_doomed(
    world: World,
    start: Any,
    robot: RobotConfig,
    steps: int,
    goals: Any = (),
    *,
    c_reach: float,
    eps: float = 1e-4,
    max_states: int = 2_000_000,
) -> int | None:
    """The decision by which every sequence has collided (a proof), or None (no answer)."""
    acts = np.ascontiguousarray(robot.action_array, dtype=np.float64)
    quanta = heading_quanta(acts, float(robot.dt))
    if quanta is None:
        return None
    q, kq = quanta
    if steps * int(np.abs(kq).max(initial=0)) >= 1 << (M_BITS - 1):
        return None  # heading indices 2**M_BITS apart would share a cell key: no proof
    ok, layer = _prove(
        np.asarray(start, dtype=np.float64)[:3].copy(),
        acts,
        kq,
        q,
        float(robot.dt),
        float(robot.radius),
        tuple(world_slots(world)),
        np.ascontiguousarray(np.asarray(goals, dtype=np.float64).reshape(-1, 2)),
        float(c_reach),
        int(steps),
        float(eps),
        int(max_states),
    )
    return int(layer) if ok == 1 else None
