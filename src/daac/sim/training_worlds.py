"""Training worlds for an Avoidance skill that a composed robot can rely on.

The Fig. 5 room and the cluttered rooms hold small free-standing obstacles in
open space. A composed robot on real maps meets other things: corridors,
doorways, thin walls, dense clutter, U-shaped traps and the walls of real
buildings. :func:`training_world` draws one of these *families* per episode
(weights in :class:`TrainingWorldsConfig`), each in a walled square room
centred on the origin (so waypoint-seeking exploration, which aims at
``[-3, 3]^2``, stays inside), and a start pose with free space around it.

Map crops cut a window out of a real ROS occupancy map (TurtleBot3 World,
AWS Bookstore), rotate it by a random angle about the window centre and turn
the boundaries of the occupied cells into line segments (runs of cell edges
merged), so every slot of a batch can hold a different crop (a BatchSim has
one occupancy grid for all slots, but any segments per slot). The start is
drawn among the crop's free cells. Training on crops uses the maps, never the
benchmark's start/goal episodes (there are no goals in avoidance training).

Everything is drawn from the caller's numpy Generator (one RNG path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from daac.sim.occupancy import OccupancyGrid, builtin_map_path, load_ros_map
from daac.sim.unmapped import ClearanceCells, UnmappedConfig, place_clutter
from daac.sim.world import Box, Circle, Obstacle, Wall, World

FAMILIES: tuple[str, ...] = ("corridor", "doorway", "thin-walls", "clutter", "u-shapes", "map-crop")


@dataclass(frozen=True)
class TrainingWorldsConfig:
    """What :func:`training_world` draws.

    Attributes:
        weights: relative frequency of each family of :data:`FAMILIES`, in order.
        half_size: (min, max) half side of the square room, metres.
        spawn_clear: free space around the start beyond the robot radius, metres.
        robot_radius: the body the start check inflates obstacles by, metres.
        maps: built-in maps the ``map-crop`` family cuts windows from.
        crop_half: half side of a map crop window, metres.
        crop_clutter: obstacles the map does not show, per m^2 of a crop's free space
            (where the robot centre fits), drawn by ``daac.sim.unmapped``'s rules (every
            gap wider than the robot by ``wall_gap``): the boxes and people of the
            ``*-unmapped`` suites. 0 (the default) leaves the crops as the maps are.
    """

    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    half_size: tuple[float, float] = (3.0, 4.0)
    spawn_clear: float = 0.3
    robot_radius: float = 0.177
    maps: tuple[str, ...] = ("turtlebot3_world", "bookstore")
    crop_half: float = 3.5
    crop_clutter: float = 0.0

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=np.float64)
        if len(w) != len(FAMILIES) or not np.all(w >= 0) or w.sum() <= 0:
            raise ValueError(f"weights must be {len(FAMILIES)} non-negative numbers, some > 0")
        if not (math.isfinite(self.crop_clutter) and 0 <= self.crop_clutter <= 2):
            raise ValueError(f"crop_clutter must be in [0, 2] per m^2, not {self.crop_clutter}")


def training_world(
    cfg: TrainingWorldsConfig, rng: np.random.Generator, family: str | None = None
) -> tuple[World, tuple[float, float, float], str]:
    """One training world, a start pose (x, y, yaw) and the family it came from."""
    if family is None:
        w = np.asarray(cfg.weights, dtype=np.float64)
        family = FAMILIES[int(rng.choice(len(FAMILIES), p=w / w.sum()))]
    for _ in range(50):
        if family == "map-crop":
            world, free = _map_crop(cfg, rng)
        else:
            h = float(rng.uniform(*cfg.half_size))
            obs = _DRAW[family](h, rng)
            world = World(obstacles=tuple(obs), bounds=(-h, -h, h, h))
            free = rng.uniform(-h + 0.4, h - 0.4, size=(256, 2))
        start = _start(world, free, cfg.robot_radius + cfg.spawn_clear, rng)
        if start is not None:
            return world, start, family
    raise RuntimeError(f"could not draw a '{family}' world with a free start")


def _start(
    world: World, cand: np.ndarray, need: float, rng: np.random.Generator
) -> tuple[float, float, float] | None:
    if len(cand) == 0:
        return None
    cand = cand[rng.permutation(len(cand))[:256]]
    ok = cand[world.clearance(cand) > need]
    if len(ok) == 0:
        return None
    return (float(ok[0, 0]), float(ok[0, 1]), float(rng.uniform(-math.pi, math.pi)))


def _discs(h: float, n: int, rng: np.random.Generator, r: tuple[float, float]) -> list[Obstacle]:
    c = rng.uniform(-h + 0.5, h - 0.5, size=(n, 2))
    return [Circle((float(x), float(y)), float(rng.uniform(*r))) for x, y in c]


def _rotate90(obs: list[Obstacle], k: int) -> list[Obstacle]:
    """Rotate shapes by k quarter turns about the origin (the room stays axis-aligned)."""
    a = k * math.pi / 2
    c, s = round(math.cos(a)), round(math.sin(a))

    def p(q: tuple[float, float]) -> tuple[float, float]:
        return (c * q[0] - s * q[1], s * q[0] + c * q[1])

    out: list[Obstacle] = []
    for o in obs:
        if isinstance(o, Circle):
            out.append(Circle(p(o.center), o.radius))
        elif isinstance(o, Wall):
            out.append(Wall(p(o.start), p(o.end), o.thickness))
        elif isinstance(o, Box):
            out.append(Box(p(o.center), o.size, o.yaw + a))
    return out


def _corridor(h: float, rng: np.random.Generator) -> list[Obstacle]:
    """Parallel walls across the room, openings at alternate ends: a serpentine corridor."""
    obs: list[Obstacle] = []
    y = -h
    end = int(rng.integers(2))
    while True:
        y += float(rng.uniform(0.7, 1.4))
        if y > h - 0.7:
            break
        t = float(rng.uniform(0.08, 0.2))
        gap = float(rng.uniform(0.8, 1.5))
        x0, x1 = (-h + gap, h) if end else (-h, h - gap)
        obs.append(Wall((x0, y), (x1, y), thickness=t))
        y += t / 2
        end = 1 - end
    obs += _discs(h, int(rng.integers(0, 3)), rng, (0.08, 0.15))
    return _rotate90(obs, int(rng.integers(4)))


def _doorway(h: float, rng: np.random.Generator) -> list[Obstacle]:
    """One or two walls across the room, each with a door 0.6-1.2 m wide."""
    obs: list[Obstacle] = []
    n = int(rng.integers(1, 3))
    for y in np.sort(rng.uniform(-h + 1.0, h - 1.0, size=n)):
        t = float(rng.uniform(0.08, 0.2))
        door = float(rng.uniform(0.6, 1.2))
        xd = float(rng.uniform(-h + 0.3, h - 0.3 - door))
        if xd > -h + 0.05:
            obs.append(Wall((-h, float(y)), (xd, float(y)), thickness=t))
        obs.append(Wall((xd + door, float(y)), (h, float(y)), thickness=t))
    obs += _discs(h, int(rng.integers(1, 5)), rng, (0.1, 0.25))
    return _rotate90(obs, int(rng.integers(4)))


def _thin_walls(h: float, rng: np.random.Generator) -> list[Obstacle]:
    """Free-standing walls 2-5 cm thick and 0.5-2.5 m long at random angles."""
    obs: list[Obstacle] = []
    for _ in range(int(rng.integers(5, 11))):
        c = rng.uniform(-h + 0.5, h - 0.5, size=2)
        a = float(rng.uniform(0, math.pi))
        d = 0.5 * float(rng.uniform(0.5, 2.5)) * np.array([math.cos(a), math.sin(a)])
        obs.append(Wall(tuple(c - d), tuple(c + d), thickness=float(rng.uniform(0.02, 0.05))))
    return obs


def _clutter(h: float, rng: np.random.Generator) -> list[Obstacle]:
    """Dense mixed clutter: 0.4-0.6 obstacles per m^2 of discs, boxes and short walls."""
    obs: list[Obstacle] = []
    count = int(round(float(rng.uniform(0.4, 0.6)) * 4 * h * h))
    for _ in range(count):
        cx, cy = rng.uniform(-h + 0.3, h - 0.3, size=2)
        c = (float(cx), float(cy))
        r = float(rng.uniform(0.08, 0.35))
        kind = rng.random()
        if kind < 0.2:
            a = float(rng.uniform(0, math.pi))
            d = 1.5 * r * np.array([math.cos(a), math.sin(a)])
            obs.append(Wall(tuple(np.add(c, -d)), tuple(np.add(c, d)), thickness=0.05))
        elif kind < 0.6:
            size = (2 * r, float(rng.uniform(0.5, 1.5)) * r)
            obs.append(Box(c, size, float(rng.uniform(0, 3.2))))
        else:
            obs.append(Circle(c, r))
    return obs


def _u_shapes(h: float, rng: np.random.Generator) -> list[Obstacle]:
    """Two to four U-shaped traps (three walls) facing random ways, plus a few discs."""
    obs: list[Obstacle] = []
    for _ in range(int(rng.integers(2, 5))):
        cx, cy = rng.uniform(-h + 1.0, h - 1.0, size=2)
        a = float(rng.uniform(-math.pi, math.pi))
        wide = float(rng.uniform(0.8, 1.6)) / 2
        arm = float(rng.uniform(0.6, 1.4))
        t = float(rng.uniform(0.05, 0.15))
        c, s = math.cos(a), math.sin(a)

        def p(
            u: float, v: float, cx: float = cx, cy: float = cy, c: float = c, s: float = s
        ) -> tuple[float, float]:
            return (float(cx + c * u - s * v), float(cy + s * u + c * v))

        obs.append(Wall(p(0, -wide), p(0, wide), t))  # the closed end
        obs.append(Wall(p(0, -wide), p(arm, -wide), t))
        obs.append(Wall(p(0, wide), p(arm, wide), t))
    obs += _discs(h, int(rng.integers(0, 4)), rng, (0.1, 0.2))
    return obs


_DRAW = {
    "corridor": _corridor,
    "doorway": _doorway,
    "thin-walls": _thin_walls,
    "clutter": _clutter,
    "u-shapes": _u_shapes,
}


@lru_cache(maxsize=8)
def _map(name: str) -> OccupancyGrid:
    return load_ros_map(builtin_map_path(name))


def _map_crop(cfg: TrainingWorldsConfig, rng: np.random.Generator) -> tuple[World, np.ndarray]:
    """A window of a random map round a random free point, at a random angle."""
    grid = _map(cfg.maps[int(rng.integers(len(cfg.maps)))])
    free = grid.free_points(0)
    centre = free[int(rng.integers(len(free)))]
    angle = float(rng.uniform(-math.pi, math.pi))
    world, free = crop_map(grid, centre, angle, cfg.crop_half)
    if cfg.crop_clutter > 0:
        world = clutter_crop(world, free, grid.resolution, cfg, rng)
    return world, free


def clutter_crop(
    world: World, free: np.ndarray, resolution: float, cfg: TrainingWorldsConfig,
    rng: np.random.Generator,
) -> World:  # fmt: skip
    """``world`` (a crop) with ``cfg.crop_clutter`` obstacles per m^2 of its free space
    added on its free cell centres ``free``, by the ``*-unmapped`` suites' rules
    (:func:`daac.sim.unmapped.place_clutter`; the start is drawn after, clear of them)."""
    ucfg = UnmappedConfig(density=cfg.crop_clutter)
    cells = ClearanceCells(free, world.clearance(free), resolution, cfg.robot_radius)
    clutter = place_clutter(ucfg, cells, rng, keep_off=np.zeros((0, 2)))
    return World(obstacles=clutter, edges=world.edges)


def crop_map(
    grid: OccupancyGrid, centre: np.ndarray, angle: float, half: float
) -> tuple[World, np.ndarray]:
    """The square window of ``grid`` of half side ``half`` round ``centre``, moved so the
    centre is the origin and rotated by ``angle``: as segments (occupied-cell boundaries
    and the window's own edges), and the window's free cell centres (M, 2) in that frame.

    A map point p lands at ``R(angle) (p - centre)``. Needs a grid without origin yaw.
    """
    if grid.origin[2] != 0.0:
        raise ValueError("crop_map needs a grid whose origin has no yaw")
    free = grid.free_points(0)
    r = grid.resolution
    x0, y0, _ = grid.origin
    j0 = max(0, int(math.floor((centre[0] - half - x0) / r)))
    i0 = max(0, int(math.floor((centre[1] - half - y0) / r)))
    n = int(math.ceil(2 * half / r))
    occ = grid.occupied[i0 : i0 + n, j0 : j0 + n]
    # cell-edge segments in the map frame, then shift the window centre to the origin
    segs = grid_segments(occ, r, (x0 + j0 * r, y0 + i0 * r))
    pts = free[np.all(np.abs(free - centre) < half - 0.2, axis=1)]
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, s], [-s, c]])  # row vectors: p @ rot rotates by +angle
    segs = np.hstack([(segs[:, :2] - centre) @ rot, (segs[:, 2:] - centre) @ rot])
    pts = (pts - centre) @ rot
    # the window's own edges, rotated: beyond them the crop is cut off, so wall it in
    e = half
    win = np.array([[-e, -e, e, -e], [e, -e, e, e], [e, e, -e, e], [-e, e, -e, -e]])
    win = np.hstack([win[:, :2] @ rot, win[:, 2:] @ rot])
    return World.from_arrays(np.vstack([segs, win]), np.zeros((0, 3))), pts


def grid_segments(occ: np.ndarray, resolution: float, origin_xy: tuple[float, float]) -> np.ndarray:
    """Boundaries between occupied and free cells as segments (K, 4), runs merged.

    ``occ[i, j]`` covers ``[j, j+1) x [i, i+1)`` cells from ``origin_xy``; space
    outside the array counts as free, so occupied cells on its rim get edges too.
    """
    occ = np.asarray(occ, dtype=bool)
    h, w = occ.shape
    pad = np.zeros((h + 2, w + 2), dtype=bool)
    pad[1:-1, 1:-1] = occ
    x0, y0 = origin_xy
    out: list[np.ndarray] = []
    # horizontal edges: between rows i-1 and i (i = 0..h), along columns
    hedge = pad[1:, 1:-1] != pad[:-1, 1:-1]  # (h+1, w)
    for i, j0, j1 in _runs(hedge):
        y = y0 + i * resolution
        out.append(np.array([x0 + j0 * resolution, y, x0 + j1 * resolution, y]))
    vedge = (pad[1:-1, 1:] != pad[1:-1, :-1]).T  # (w+1, h): between columns j-1 and j
    for j, i0, i1 in _runs(vedge):
        x = x0 + j * resolution
        out.append(np.array([x, y0 + i0 * resolution, x, y0 + i1 * resolution]))
    return np.vstack(out) if out else np.zeros((0, 4))


def _runs(mask: np.ndarray) -> list[tuple[int, int, int]]:
    """(row, start, end) of every run of True along each row of a 2-D mask."""
    m = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    m[:, 1:-1] = mask
    d = np.diff(m, axis=1)
    rs, cs = np.nonzero(d == 1)
    _, ce = np.nonzero(d == -1)
    return list(zip(rs.tolist(), cs.tolist(), ce.tolist(), strict=True))
