"""Built-in scenarios by name, and the one resolver for names and paths.

Generated: ``goal-training`` (Fig. 4), ``avoid-training`` (Fig. 5),
``cluttered`` (benchmark worlds), ``turtlebot3-world`` and ``bookstore``
(start/goal pairs on real ROS maps), ``turtlebot3-world-unmapped`` and
``bookstore-unmapped`` (the same pairs among obstacles the map does not show),
``training-worlds`` (mixed avoidance training worlds), ``partner-worlds`` (half
``cluttered-dense`` rooms, half ``training-worlds``). Listed (YAML files
shipped in ``daac/data/scenarios``): ``open-corner`` (Fig. 8), ``three-goals``
(Fig. 9), ``turtlebot3-tour``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property, partial
from pathlib import Path

import numpy as np

from daac.errors import DaacInputError, did_you_mean
from daac.sim import constants as C
from daac.sim.batch import BatchSim
from daac.sim.occupancy import OccupancyGrid, builtin_map_path, load_ros_map
from daac.sim.procedural import (
    DENSE,
    ClutteredConfig,
    RoomConfig,
    cluttered_episode,
    fill_rooms,
    room_from_slot,
)
from daac.sim.scenario import Episode, Scenario
from daac.sim.training_worlds import TrainingWorldsConfig, training_world
from daac.sim.unmapped import UNMAPPED_DENSITY, ClutterField, UnmappedConfig, draw_unmapped
from daac.sim.world import World

DATA = Path(__file__).resolve().parent.parent / "data"
SCENARIO_DIR = DATA / "scenarios"


@dataclass
class GoalTraining(Scenario):
    """Fig. 4: an empty unbounded world; robot at the origin facing +x, goal uniform
    in the ``side`` x ``side`` square centred on it, at least ``min_distance`` away."""

    name: str = "goal-training"
    max_steps_per_goal: int = C.GOAL_MAX_STEPS
    side: float = 10.0
    min_distance: float = 0.5
    world: World = field(default_factory=World)

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        g = self._goals(rng, 1)[0]
        return Episode(self.world, (0.0, 0.0, 0.0), ((float(g[0]), float(g[1])),))

    def _goals(self, rng: np.random.Generator, n: int) -> np.ndarray:
        g = rng.uniform(-self.side / 2, self.side / 2, size=(n, 2))
        bad = np.hypot(g[:, 0], g[:, 1]) < self.min_distance
        while bad.any():
            g[bad] = rng.uniform(-self.side / 2, self.side / 2, size=(int(bad.sum()), 2))
            bad = np.hypot(g[:, 0], g[:, 1]) < self.min_distance
        return g

    def reset_slots(
        self,
        sim: BatchSim,
        idx: np.ndarray,
        rng: np.random.Generator,
        episode_index: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        for i in idx:
            sim.set_world(int(i), self.world)
        sim.pose[idx] = 0.0
        return self._goals(rng, len(idx))[:, None, :], np.ones(len(idx), dtype=np.int64)


@dataclass
class AvoidTraining(Scenario):
    """Fig. 5: a walled ~7 x 7 m room filled with small obstacles, re-drawn every
    episode in a kernel; robot at the origin with a uniform random heading. No goal."""

    name: str = "avoid-training"
    max_steps_per_goal: int = C.AVOID_MAX_STEPS
    room: RoomConfig = field(default_factory=RoomConfig)
    max_goals: int = 0

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        sim = BatchSim(1, self.robot, self.lidar)
        self.reset_slots(sim, np.zeros(1, dtype=np.int64), rng)
        x, y, yaw = sim.pose[0]
        world = room_from_slot(
            sim.segs[0, : sim.nseg[0]], sim.circs[0, : sim.ncirc[0]], self.room.half_size
        )
        return Episode(world, (float(x), float(y), float(yaw)), ())

    def reset_slots(
        self,
        sim: BatchSim,
        idx: np.ndarray,
        rng: np.random.Generator,
        episode_index: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        r = self.room
        sim.reserve(r.max_segments, r.num_circles)
        u = rng.random((len(idx), r.uniforms_per_room))
        fill_rooms(
            np.ascontiguousarray(idx, dtype=np.int64),
            u,
            sim.segs,
            sim.nseg,
            sim.circs,
            sim.ncirc,
            sim.pose,
            r.half_size,
            r.num_boxes,
            r.num_circles,
            *r.box_size,
            *r.circle_radius,
            r.spawn_clear,
            r.wall_margin,
        )
        sim.use_grid[idx] = False
        sim.mark_world_changed(idx, partial(room_from_slot, half=r.half_size))
        return np.zeros((len(idx), 0, 2)), np.zeros(len(idx), dtype=np.int64)


@dataclass
class Cluttered(Scenario):
    """Seeded procedural benchmark worlds: a walled room, mixed clutter, one reachable goal."""

    name: str = "cluttered"
    max_steps_per_goal: int = 400
    config: ClutteredConfig = field(default_factory=ClutteredConfig)

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        world, start, goals = cluttered_episode(self.config, rng)
        x, y, yaw = (float(v) for v in start)
        return Episode(world, (x, y, yaw), tuple(map(tuple, goals.tolist())))


@dataclass
class TrainingWorlds(Scenario):
    """Avoidance training worlds of many kinds (``daac.sim.training_worlds``): corridors,
    doorways, thin walls, dense clutter, U-shapes and crops of real maps. No goal."""

    name: str = "training-worlds"
    max_steps_per_goal: int = C.AVOID_MAX_STEPS
    config: TrainingWorldsConfig = field(default_factory=TrainingWorldsConfig)
    max_goals: int = 0

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        world, start, _ = training_world(self.config, rng)
        return Episode(world, start, ())


@dataclass
class Mixture(Scenario):
    """Each episode drawn from one of ``parts`` (map-free generated scenarios, ``MIXABLE``),
    part k with probability ``weights[k] / sum(weights)``, from the caller's Generator.

    Training in more than one kind of world; the default, ``partner-worlds``, is half
    the ``cluttered-dense`` rooms, half ``training-worlds`` draws (docs/TRAINING.md,
    "Session 12"). Only the parts' worlds, starts and goals are used: the mixture's robot,
    lidar and ``max_steps_per_goal`` are the ones the env simulates, and ``max_goals`` is
    set from the parts. If any part has no goals, no episode has any (``max_goals`` 0),
    so the mixture is an avoidance scenario throughout: ``daac eval`` scores survival,
    and goal or navigation tasks refuse it with their one error.
    """

    name: str = "partner-worlds"
    max_steps_per_goal: int = C.AVOID_MAX_STEPS
    parts: tuple[str, ...] = ("cluttered-dense", "training-worlds")
    weights: tuple[float, ...] = (1.0, 1.0)
    scenarios: tuple[Scenario, ...] = field(init=False, repr=False)
    probabilities: np.ndarray = field(init=False, repr=False)  # weights / sum(weights)

    def __post_init__(self) -> None:
        if isinstance(self.parts, str) or not self.parts:
            raise DaacInputError(
                f"{self.parts!r}", field="parts", expected="a list of scenario names, at least one"
            )
        for part in self.parts:
            if part not in MIXABLE:
                why = "cannot be mixed (a map or a mixture)" if part in GENERATED else "unknown"
                raise DaacInputError(
                    f"part '{part}': {why}",
                    field="parts",
                    expected=f"a map-free generated scenario: {', '.join(MIXABLE)}",
                    hint=did_you_mean(part, MIXABLE),
                )
        try:
            if isinstance(self.weights, str):  # "11" is not (1, 1)
                raise TypeError
            w = np.array([float(x) for x in self.weights], dtype=np.float64)
        except (TypeError, ValueError):
            w = np.array([np.nan])
        if w.shape != (len(self.parts),):
            raise DaacInputError(
                f"{len(self.parts)} parts, weights {self.weights!r}",
                field="weights",
                expected="one number per part",
            )
        if not (np.all(np.isfinite(w)) and np.all(w >= 0) and w.sum() > 0):
            raise DaacInputError(
                f"{list(self.weights)}", field="weights", expected="finite, >= 0, some > 0"
            )
        self.probabilities = w / w.sum()
        self.scenarios = tuple(GENERATED[part]() for part in self.parts)
        goals = [sc.max_goals for sc in self.scenarios]
        self.max_goals = 0 if min(goals) == 0 else max(goals)

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        k = int(rng.choice(len(self.parts), p=self.probabilities))
        ep = self.scenarios[k].episode(index, rng)
        return ep if self.max_goals else replace(ep, goals=())


@dataclass
class MapPairs(Scenario):
    """Start/goal pairs drawn on a ROS occupancy map: both with ``clearance`` metres
    beyond the robot radius, in the same free region, ``min_distance`` apart."""

    name: str = "turtlebot3-world"
    max_steps_per_goal: int = 400
    map_path: str = ""
    clearance: float = 0.15
    min_distance: float = 1.5

    def __post_init__(self) -> None:
        if self.grid is None:
            self.grid = load_ros_map(self.map_path or builtin_map_path("turtlebot3_world"))
        self.bounds_hint = self.world.extent()

    @cached_property
    def world(self) -> World:
        return World(grid=self.grid)

    @cached_property
    def _free(self) -> tuple[np.ndarray, np.ndarray]:
        """Candidate points and the label of the free region each lies in."""
        grid: OccupancyGrid = self.grid  # type: ignore[assignment]
        pts = grid.free_points(0)
        keep = self.world.clearance(pts) > self.robot.radius + self.clearance
        pts = pts[keep]
        cells = np.floor(grid._to_grid(pts) / grid.resolution).astype(np.int64)
        return pts, _components(cells)

    def _draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n start/goal pairs as rows (sx, sy, yaw, gx, gy), drawn in vectorised batches."""
        pts, label = self._free
        out = np.empty((0, 5))
        for _ in range(100):
            a, b = rng.integers(len(pts), size=(2, 8 * n))
            ok = (label[a] == label[b]) & (np.hypot(*(pts[a] - pts[b]).T) >= self.min_distance)
            yaw = rng.uniform(-np.pi, np.pi, size=8 * n)
            rows = np.column_stack([pts[a], yaw, pts[b]])[ok]
            out = np.vstack([out, rows])
            if len(out) >= n:
                return out[:n]
        raise RuntimeError(f"{self.name}: found no start/goal pair; lower min_distance")

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        sx, sy, yaw, gx, gy = self._draw(rng, 1)[0].tolist()
        return Episode(self.world, (sx, sy, yaw), ((gx, gy),))

    def reset_slots(
        self,
        sim: BatchSim,
        idx: np.ndarray,
        rng: np.random.Generator,
        episode_index: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        rows = self._draw(rng, len(idx))
        for i in idx:
            sim.set_world(int(i), self.world)
        sim.pose[idx] = rows[:, :3]
        return rows[:, None, 3:5].copy(), np.ones(len(idx), dtype=np.int64)


@dataclass
class UnmappedMapPairs(MapPairs):
    """:class:`MapPairs` among obstacles the map does not show (``daac.sim.unmapped``).

    Episode k of seed s has the plain suite's start and goal (they are drawn first,
    from the same Generator); the clutter is drawn after them. The episode's
    ``known_world`` is the bare map, what ``--planner astar`` plans on; the lidar
    and collisions see the clutter too.
    """

    name: str = "turtlebot3-world-unmapped"
    unmapped: UnmappedConfig = field(default_factory=UnmappedConfig)

    @cached_property
    def clutter_field(self) -> ClutterField:
        """The map's clearance lattice the clutter is placed on (computed once)."""
        return ClutterField(self.world, self.robot.radius)

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        plain = super().episode(index, rng)
        start, goal = np.array(plain.start[:2]), np.array(plain.goals[0])
        obs = draw_unmapped(self.unmapped, self.clutter_field, rng, start, goal)
        world = World(obstacles=obs, grid=self.grid)
        return Episode(world, plain.start, plain.goals, known_world=self.world)

    # one episode at a time (each has its own world), as the evaluation runner draws them
    reset_slots = Scenario.reset_slots


def _components(cells: np.ndarray) -> np.ndarray:
    """Label 4-connected clusters of grid cells given by their integer indices (M, 2)."""
    keys = {(int(a), int(b)): k for k, (a, b) in enumerate(cells)}
    label = np.full(len(cells), -1, dtype=np.int64)
    for k0, key0 in enumerate(keys):
        if label[keys[key0]] >= 0:
            continue
        q = deque([key0])
        label[keys[key0]] = k0
        while q:
            cx, cy = q.popleft()
            for nb in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
                j = keys.get(nb)
                if j is not None and label[j] < 0:
                    label[j] = k0
                    q.append(nb)
    return label


def ClutteredDense(**kw: object) -> Cluttered:
    """The denser first benchmark design (``procedural.DENSE``)."""
    return Cluttered(**{"name": "cluttered-dense", "config": DENSE, **kw})  # type: ignore[arg-type]


def _bookstore_defaults(name: str) -> dict[str, object]:
    return {
        "name": name,
        "map_path": str(builtin_map_path("bookstore")),
        "min_distance": 3.0,
        "max_steps_per_goal": 1000,
    }


def Bookstore(**kw: object) -> MapPairs:
    """Start/goal pairs on the AWS RoboMaker Bookstore map (~15 x 15 m of shelves and
    tables): pairs at least 3 m apart, 1000 steps (200 s) per goal for the longer trips."""
    return MapPairs(**{**_bookstore_defaults("bookstore"), **kw})  # type: ignore[arg-type]


def BookstoreUnmapped(**kw: object) -> UnmappedMapPairs:
    """``bookstore``'s pairs among obstacles the map does not show (:class:`UnmappedMapPairs`)."""
    defaults = _bookstore_defaults("bookstore-unmapped")
    return UnmappedMapPairs(**{**defaults, **kw})  # type: ignore[arg-type]


def CropsUnmapped(**kw: object) -> TrainingWorlds:
    """``training-worlds``' map crops only, with obstacles the maps do not show on them at
    the ``*-unmapped`` suites' density (:data:`UNMAPPED_DENSITY`). No goal (session 21)."""
    cfg = TrainingWorldsConfig(weights=(0, 0, 0, 0, 0, 1), crop_clutter=UNMAPPED_DENSITY)
    return TrainingWorlds(**{"name": "crops-unmapped", "config": cfg, **kw})  # type: ignore[arg-type]


def PartnerCrops(**kw: object) -> Mixture:
    """Two thirds ``cluttered-dense`` rooms, one third ``crops-unmapped`` (session 21)."""
    defaults = {"name": "partner-crops", "parts": ("cluttered-dense", "crops-unmapped")}
    return Mixture(**{**defaults, "weights": (2.0, 1.0), **kw})  # type: ignore[arg-type]


def PartnerCropsHalf(**kw: object) -> Mixture:
    """Half ``cluttered-dense`` rooms, half ``crops-unmapped`` (session 21, rule 2)."""
    defaults = {"name": "partner-crops-half", "parts": ("cluttered-dense", "crops-unmapped")}
    return Mixture(**{**defaults, "weights": (1.0, 1.0), **kw})  # type: ignore[arg-type]


GENERATED: dict[str, Callable[..., Scenario]] = {
    "goal-training": GoalTraining,
    "avoid-training": AvoidTraining,
    "cluttered": Cluttered,
    "cluttered-dense": ClutteredDense,
    "turtlebot3-world": MapPairs,
    "bookstore": Bookstore,
    "turtlebot3-world-unmapped": UnmappedMapPairs,
    "bookstore-unmapped": BookstoreUnmapped,
    "training-worlds": TrainingWorlds,
    "partner-worlds": Mixture,
    "crops-unmapped": CropsUnmapped,
    "partner-crops": PartnerCrops,
    "partner-crops-half": PartnerCropsHalf,
}


MIXABLE: tuple[str, ...] = (
    "goal-training",
    "avoid-training",
    "cluttered",
    "cluttered-dense",
    "training-worlds",
    "crops-unmapped",
)
"""The generated scenarios a :class:`Mixture` may hold: map-free ones (a BatchSim holds one
occupancy grid for all its slots), not mixtures."""


def scenario_names() -> list[str]:
    """Every built-in scenario name."""
    return sorted([*GENERATED, *(p.stem for p in SCENARIO_DIR.glob("*.yaml"))])


def load_scenario(name_or_path: str | Path | Scenario, **overrides: object) -> Scenario:
    """A scenario by built-in name or YAML path; ``overrides`` set generated ones' fields."""
    if isinstance(name_or_path, Scenario):
        return name_or_path
    key = str(name_or_path)
    if key in GENERATED:
        try:
            return GENERATED[key](**overrides)
        except TypeError as e:
            raise DaacInputError(str(e), field=key, expected="valid scenario options") from None
    if overrides:
        raise DaacInputError(
            f"options {sorted(overrides)} only apply to generated scenarios", field=key
        )
    from daac.sim.scenario_file import load_scenario_file

    packaged = SCENARIO_DIR / f"{key}.yaml"
    if packaged.is_file():
        return load_scenario_file(packaged)
    path = Path(key)
    if key.strip() and (path.suffix in (".yaml", ".yml") or path.exists()):  # '' reads as '.'
        return load_scenario_file(path)
    raise DaacInputError(
        f"unknown scenario '{key}'",
        field="scenario",
        expected=f"a YAML path or one of {', '.join(scenario_names())}",
        hint=did_you_mean(key, scenario_names()),
    )
