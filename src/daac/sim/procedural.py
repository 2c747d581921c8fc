"""Procedural worlds: the avoid-training room (re-drawn in a kernel) and cluttered worlds.

The room filler runs inside numba on uniforms drawn from the caller's numpy
Generator, so a reset costs microseconds and the one RNG path is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from daac.sim.kernels import clearance_batch
from daac.sim.world import Box, Circle, Obstacle, Polygon, Wall, World

_U_PER_OBSTACLE = 6  # uniforms one candidate obstacle consumes


@dataclass(frozen=True)
class RoomConfig:
    """The avoid-training room (Fig. 5): a walled square filled with small obstacles.

    Attributes:
        half_size: half the side of the square room, metres (3.5 -> 7 x 7 m).
        num_boxes / num_circles: obstacles drawn per episode.
        box_size: (min, max) side of a box obstacle, metres.
        circle_radius: (min, max) radius of a disc obstacle, metres.
        spawn_clear: no obstacle comes closer than this to the spawn point (origin), metres.
        wall_margin: obstacle centres stay this far inside the walls, metres: the
            robot cannot stop or turn on the spot (its U-turn needs ~1 m), so an
            obstacle close to a wall makes a pocket it cannot leave.
    """

    half_size: float = 3.5
    num_boxes: int = 4
    num_circles: int = 6
    box_size: tuple[float, float] = (0.2, 0.5)
    circle_radius: tuple[float, float] = (0.1, 0.25)
    spawn_clear: float = 0.7
    wall_margin: float = 0.8

    @property
    def uniforms_per_room(self) -> int:
        return 1 + 4 * (self.num_boxes + self.num_circles) * _U_PER_OBSTACLE

    @property
    def max_segments(self) -> int:
        return 4 + 4 * self.num_boxes


@nb.njit(cache=True, nogil=True)
def fill_rooms(
    idx: np.ndarray,
    u: np.ndarray,
    segs: np.ndarray,
    nseg: np.ndarray,
    circs: np.ndarray,
    ncirc: np.ndarray,
    pose: np.ndarray,
    half: float,
    num_boxes: int,
    num_circles: int,
    bmin: float,
    bmax: float,
    rmin: float,
    rmax: float,
    spawn_clear: float,
    margin: float,
) -> None:
    """Write a fresh room into each slot of ``idx`` and put its robot at the origin.

    Candidates whose footprint reaches within ``spawn_clear`` of the origin are
    skipped; each obstacle has up to four tries from its own block of ``u``.
    """
    for j in range(idx.shape[0]):
        i = idx[j]
        # four walls, inner faces
        segs[i, 0, 0] = -half
        segs[i, 0, 1] = -half
        segs[i, 0, 2] = half
        segs[i, 0, 3] = -half
        segs[i, 1, 0] = half
        segs[i, 1, 1] = -half
        segs[i, 1, 2] = half
        segs[i, 1, 3] = half
        segs[i, 2, 0] = half
        segs[i, 2, 1] = half
        segs[i, 2, 2] = -half
        segs[i, 2, 3] = half
        segs[i, 3, 0] = -half
        segs[i, 3, 1] = half
        segs[i, 3, 2] = -half
        segs[i, 3, 3] = -half
        ns = 4
        nc = 0
        pos = 1
        lim = half - margin
        for ob in range(num_boxes + num_circles):
            is_box = ob < num_boxes
            for _try in range(4):
                cx = -lim + 2.0 * lim * u[j, pos]
                cy = -lim + 2.0 * lim * u[j, pos + 1]
                if is_box:
                    w = bmin + (bmax - bmin) * u[j, pos + 2]
                    h = bmin + (bmax - bmin) * u[j, pos + 3]
                    yaw = math.pi * u[j, pos + 4]
                    reach = 0.5 * math.sqrt(w * w + h * h)
                else:
                    r = rmin + (rmax - rmin) * u[j, pos + 2]
                    reach = r
                pos += _U_PER_OBSTACLE
                if math.sqrt(cx * cx + cy * cy) - reach < spawn_clear:
                    continue
                if is_box:
                    c = math.cos(yaw)
                    s = math.sin(yaw)
                    xs = (-0.5 * w, 0.5 * w, 0.5 * w, -0.5 * w)
                    ys = (-0.5 * h, -0.5 * h, 0.5 * h, 0.5 * h)
                    for e in range(4):
                        f = (e + 1) % 4
                        segs[i, ns, 0] = cx + c * xs[e] - s * ys[e]
                        segs[i, ns, 1] = cy + s * xs[e] + c * ys[e]
                        segs[i, ns, 2] = cx + c * xs[f] - s * ys[f]
                        segs[i, ns, 3] = cy + s * xs[f] + c * ys[f]
                        ns += 1
                else:
                    circs[i, nc, 0] = cx
                    circs[i, nc, 1] = cy
                    circs[i, nc, 2] = r
                    nc += 1
                break
        nseg[i] = ns
        ncirc[i] = nc
        pose[i, 0] = 0.0
        pose[i, 1] = 0.0
        pose[i, 2] = math.pi * (2.0 * u[j, 0] - 1.0)


def room_world(cfg: RoomConfig, rng: np.random.Generator) -> World:
    """One avoid-training room as a World of shapes (the same draw the kernel makes)."""
    segs = np.zeros((1, cfg.max_segments, 4))
    circs = np.zeros((1, cfg.num_circles, 3))
    nseg = np.zeros(1, dtype=np.int64)
    ncirc = np.zeros(1, dtype=np.int64)
    pose = np.zeros((1, 3))
    u = rng.random((1, cfg.uniforms_per_room))
    fill_rooms(
        np.zeros(1, dtype=np.int64),
        u,
        segs,
        nseg,
        circs,
        ncirc,
        pose,
        cfg.half_size,
        cfg.num_boxes,
        cfg.num_circles,
        *cfg.box_size,
        *cfg.circle_radius,
        cfg.spawn_clear,
        cfg.wall_margin,
    )
    return room_from_slot(segs[0, : nseg[0]], circs[0, : ncirc[0]], cfg.half_size)


def room_from_slot(segs: np.ndarray, circs: np.ndarray, half: float) -> World:
    """The World a ``fill_rooms`` slot holds: 4 walls (the bounds), boxes as 4-edge groups."""
    boxes = [
        Polygon(tuple(map(tuple, segs[k : k + 4, :2].tolist()))) for k in range(4, len(segs), 4)
    ]
    discs = [Circle((float(x), float(y)), float(r)) for x, y, r in circs]
    return World(obstacles=(*boxes, *discs), bounds=(-half, -half, half, half))


@dataclass(frozen=True)
class ClutteredConfig:
    """Seeded procedural worlds for benchmarks: a walled room, mixed clutter, one goal.

    Attributes:
        size: (min, max) side of the square room, metres.
        density: obstacles per square metre of room.
        radius: (min, max) obstacle half-extent, metres.
        wall_fraction: share of obstacles that are thin walls (the rest: boxes, discs).
        min_goal_distance: straight-line start-to-goal distance, at least (metres).
        start_clearance: free space around start and goal beyond the robot radius, metres.
        robot_radius: the body the reachability check inflates obstacles by.
        wall_margin: obstacle centres stay this far inside the room's walls, metres.
        path_margin: a goal counts as reachable when a path keeps this much free
            space beyond the robot radius (the robot cannot turn on the spot, so
            a gap barely wider than its body is not a way through), metres.

    The defaults are the ``cluttered`` benchmark; :data:`DENSE` is ``cluttered-dense``.
    """

    size: tuple[float, float] = (6.0, 9.0)
    density: float = 0.2
    radius: tuple[float, float] = (0.1, 0.35)
    wall_fraction: float = 0.1
    min_goal_distance: float = 3.0
    start_clearance: float = 0.25
    robot_radius: float = 0.177
    wall_margin: float = 0.6
    path_margin: float = 0.1


DENSE = ClutteredConfig(
    density=0.25, radius=(0.15, 0.5), wall_fraction=0.2, wall_margin=0.3, path_margin=0.02
)
"""The first benchmark design, kept as ``cluttered-dense``: bigger obstacles, more thin
walls, obstacles up to 0.3 m from the walls, gaps 0.04 m wider than the robot count."""


def _connected(
    world: World,
    start: np.ndarray,
    goal: np.ndarray,
    inflate: float,
    bounds: tuple[float, float, float, float],
    res: float = 0.1,
) -> bool:
    """Is there a path of cells with clearance > inflate from start to goal? (flood fill)."""
    x0, y0, x1, y1 = bounds
    nx, ny = int((x1 - x0) / res) + 1, int((y1 - y0) / res) + 1
    xs = x0 + res * np.arange(nx)
    ys = y0 + res * np.arange(ny)
    pts = np.stack(np.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)
    free = (clearance_batch(pts, world, inflate + 1.0) > inflate).reshape(ny, nx)
    s = (round((start[1] - y0) / res), round((start[0] - x0) / res))
    g = (round((goal[1] - y0) / res), round((goal[0] - x0) / res))
    return bool(free[s] and free[g] and reaches(free, s[0], s[1], g[0], g[1]))


@nb.njit(cache=True, nogil=True)
def reaches(free: np.ndarray, sr: int, sc: int, gr: int, gc: int) -> bool:
    """Does a 4-connected path of ``free`` cells join (sr, sc) to (gr, gc)? (flood fill)."""
    ny, nx = free.shape
    if not (free[sr, sc] and free[gr, gc]):
        return False
    seen = np.zeros((ny, nx), dtype=np.bool_)
    stack = np.empty(ny * nx, dtype=np.int64)
    seen[sr, sc] = True
    stack[0] = sr * nx + sc
    top = 1
    while top > 0:
        top -= 1
        r, c = divmod(stack[top], nx)
        if r == gr and c == gc:
            return True
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            rr, cc = r + dr, c + dc
            if 0 <= rr < ny and 0 <= cc < nx and free[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                stack[top] = rr * nx + cc
                top += 1
    return False


def cluttered_episode(
    cfg: ClutteredConfig, rng: np.random.Generator, max_tries: int = 200
) -> tuple[World, np.ndarray, np.ndarray]:
    """A random walled room with clutter, a start pose and a reachable goal."""
    for _ in range(max_tries):
        side = rng.uniform(*cfg.size)
        h = side / 2
        count = int(round(cfg.density * side * side))
        obs: list[Obstacle] = []
        for _k in range(count):
            c = rng.uniform(-h + cfg.wall_margin, h - cfg.wall_margin, size=2)
            r = rng.uniform(*cfg.radius)
            kind = rng.random()
            if kind < cfg.wall_fraction:
                a = rng.uniform(0, np.pi)
                d = 1.5 * r * np.array([np.cos(a), np.sin(a)])
                obs.append(Wall(tuple(c - d), tuple(c + d), thickness=0.1))
            elif kind < 0.5 + cfg.wall_fraction / 2:
                obs.append(Box(tuple(c), (2 * r, rng.uniform(0.5, 1.5) * r), rng.uniform(0, np.pi)))
            else:
                obs.append(Circle(tuple(c), r))
        world = World(obstacles=tuple(obs), bounds=(-h, -h, h, h))
        need = cfg.robot_radius + cfg.start_clearance
        cand = rng.uniform(-h + need, h - need, size=(64, 2))
        ok = cand[world.clearance(cand) > need]
        if len(ok) < 2:
            continue
        start = ok[0]
        far = ok[np.hypot(*(ok - start).T) >= cfg.min_goal_distance]
        if len(far) == 0:
            continue
        goal = far[0]
        if not _connected(world, start, goal, cfg.robot_radius + cfg.path_margin, (-h, -h, h, h)):
            continue
        yaw = rng.uniform(-np.pi, np.pi)
        return world, np.array([start[0], start[1], yaw]), goal[None, :]
    raise RuntimeError("could not draw a cluttered world with a reachable goal; lower density")
