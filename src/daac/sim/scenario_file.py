"""Scenario files: strict YAML -> :class:`ListedScenario`, and back.

The format (docs/scenarios.md, "File format")::

    name: open-corner
    world:
      bounds: [xmin, ymin, xmax, ymax]          # optional; omitted = unbounded
      map: ../maps/turtlebot3_world/map.yaml    # optional, relative to this file's folder
      obstacles:                                # optional, each item a one-key mapping
        - circle: {center: [x, y], radius: r}
        - box: {center: [x, y], size: [w, h], yaw: 0.0}
        - polygon: {points: [[x, y], [x, y], [x, y]]}
        - wall: {from: [x, y], to: [x, y], thickness: 0.1}
      unmapped:                                 # optional, the same shapes: in the world,
        - circle: {center: [x, y], radius: r}   # not on the planner's map
    episodes:
      - start: [x, y, yaw]                      # metres, radians
        goals: [[x, y], [x, y]]                 # reached in this order
    max_steps_per_goal: 500
    robot: {radius: 0.177, dt: 0.2}             # optional overrides of RobotConfig
    lidar: {beams: 108, fov_deg: 270, range: [0.06, 4.0], noise_std: 0.01}
    description: free text                      # optional

Every problem with a file, from a missing file to a start pose inside a wall,
becomes one :class:`~daac.errors.DaacInputError` naming the file, the field as
a user reads it (``episodes[2].goals[0]``) and what was expected; an unknown key
comes with the nearest valid one.

The pieces: :mod:`daac.sim.scenario_schema` (what each key holds),
:mod:`daac._schema_errors` (pydantic errors as DaacInputErrors) and
:mod:`daac._yaml` (the one strict YAML reader, shared with map files).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from daac._schema_errors import translate
from daac._yaml import FlowDict, FlowList, ScenarioDumper, read_yaml_mapping
from daac.errors import DaacInputError
from daac.sim import constants as C
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.occupancy import OccupancyGrid, load_ros_map
from daac.sim.scenario import Episode, ListedScenario
from daac.sim.scenario_schema import ObstacleSpec, ScenarioSpec, WorldSpec
from daac.sim.world import Box, Circle, Obstacle, Polygon, Wall, World

__all__ = ["dump_scenario_yaml", "load_scenario_file"]

#: Files bigger than this get a note on stderr while they load (YAML parsing is ~5 s/MB).
BIG_FILE_BYTES = 2_000_000
#: Padding (metres) around the world's extent when a file gives no bounds.
BOUNDS_HINT_PAD = 0.5


# --------------------------------------------------------------------------- load

# The map path of each loaded grid as the file gave it, for dump_scenario_yaml.
_MAP_TEXT: weakref.WeakKeyDictionary[OccupancyGrid, str] = weakref.WeakKeyDictionary()


def _config(cls: type, block: str, kwargs: dict[str, Any], file: str) -> Any:
    """``cls(**kwargs)``; the schema checked each field, so a rejection names the block."""
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as e:
        raise DaacInputError(f"rejected by {cls.__name__}: {e}", file=file, field=block) from None


def _obstacle(spec: ObstacleSpec) -> Obstacle:
    """The World shape of one validated obstacle item."""
    if spec.circle is not None:
        c = spec.circle
        return Circle((c.center[0], c.center[1]), c.radius)
    if spec.box is not None:
        b = spec.box
        return Box((b.center[0], b.center[1]), (b.size[0], b.size[1]), b.yaw)
    if spec.polygon is not None:
        return Polygon(tuple((p[0], p[1]) for p in spec.polygon.points))
    w = spec.wall
    assert w is not None  # _one_kind guarantees one kind
    return Wall((w.start[0], w.start[1]), (w.to[0], w.to[1]), w.thickness)


def _load_map(text: str, path: Path, file: str) -> OccupancyGrid:
    """The ROS map ``text`` names, relative to the scenario file's folder."""
    resolved = path.parent / Path(text).expanduser()
    expected = "a ROS map_server map YAML file, relative to the scenario file's folder or absolute"
    if not resolved.is_file():
        what = "is not a file" if resolved.exists() else "not found"
        raise DaacInputError(
            f"map file {os.path.abspath(resolved)!s} {what}",
            file=file,
            field="world.map",
            expected=expected,
        )
    try:
        grid = load_ros_map(resolved)
    except DaacInputError as e:
        raise DaacInputError(f"cannot load the map: {e}", file=file, field="world.map") from e
    _MAP_TEXT[grid] = text
    return grid


def _fmt(p: tuple[float, ...]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in p) + "]"


def _check_leg(
    before: Sequence[float], goal: Sequence[float], i: int, j: int, file: str | Path | None
) -> None:
    """A goal farther than the reach distance c_reach^g (eq. 10, ``C.C_REACH``) from the start, or
    from the goal before it: nearer, it counts as reached without a step driven (an
    episode that succeeds at once, with SPL 0)."""
    gap = math.dist(before[:2], goal)
    if gap <= C.C_REACH:
        after = "the start" if j == 0 else f"goals[{j - 1}]"
        raise DaacInputError(
            f"is {gap:.3g} m from {after}, within the reach distance {C.C_REACH:g} m: it"
            " would count as reached at once",
            file=file,
            field=f"episodes[{i}].goals[{j}]",
            expected=f"a goal more than {C.C_REACH:g} m from {after}",
        )


def _check_point(
    world: World,
    xy: tuple[float, float],
    field: str,
    file: str,
    radius: float | None,
    names: tuple[str, ...] = (),
    *,
    in_shape: bool,
    clearance: float = math.inf,
) -> None:
    """Raise if ``xy`` is outside the bounds, in a shape (``in_shape``) or on a map obstacle
    cell; with a ``radius`` (a start), also if the robot disc there would touch an obstacle
    (its ``clearance``). ``names`` are the file's names of ``world.obstacles`` (default
    ``world.obstacles[k]``). The shapes are tested for every point at once by the caller
    (:func:`_shape_tests`): one pass over 10^4 obstacles, not one a point."""
    pt = np.array([xy], dtype=np.float64)
    here = _fmt(xy)
    if world.bounds is not None:
        x0, y0, x1, y1 = world.bounds
        if not (x0 < xy[0] < x1 and y0 < xy[1] < y1):
            raise DaacInputError(
                f"{here} is outside the world bounds {_fmt(world.bounds)}",
                file=file,
                field=field,
                expected="a point strictly inside world.bounds",
            )
    for k, obstacle in enumerate(world.obstacles if in_shape else ()):  # which one, for the message
        if World(obstacles=(obstacle,)).inside_obstacle(pt)[0]:
            kind = type(obstacle).__name__.lower()
            name = names[k] if k < len(names) else f"world.obstacles[{k}]"
            raise DaacInputError(
                f"{here} is inside obstacle {name} ({kind})",
                file=file,
                field=field,
                expected="a point in free space",
            )
    grid = world.grid  # a map world has no bounds (the schema refuses both)
    if grid is not None and not grid.on_image(pt)[0]:  # a wrong frame or origin, likely
        box, yaw = _fmt(grid.extent()), grid.origin[2]
        where = f"covers {box}" if not yaw else f"is turned by its yaw {yaw:g} rad within {box}"
        raise DaacInputError(
            f"{here} is outside the map image (world.map {where})",
            file=file,
            field=field,
            expected="a point on the map image (its free cells)",
        )
    if world.grid is not None and world.grid.occupied_at(pt)[0]:
        raise DaacInputError(
            f"{here} is on an occupied or unknown cell of the map (world.map)",
            file=file,
            field=field,
            expected="a point on a free map cell",
        )
    if radius is not None and clearance <= radius:
        raise DaacInputError(
            f"the robot disc overlaps an obstacle: clearance {clearance:.3f} m at {here}"
            f" is not more than the robot radius {radius:g} m",
            file=file,
            field=field,
            expected="a start farther than the robot radius from every obstacle",
        )


def _shape_tests(
    world: World, points: np.ndarray, starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(in a shape? (M,) for ``points``, clearance (S,) for ``starts``), each in one call."""
    shapes = World(obstacles=world.obstacles)
    in_shape = shapes.inside_obstacle(points) if world.obstacles else np.zeros(len(points), bool)
    return in_shape, world.clearance(starts)


def _bounds_hint(world: World, episodes: tuple[Episode, ...]) -> tuple[float, float, float, float]:
    """The bounds, else the world's extent grown to hold every start and goal, padded."""
    if world.bounds is not None:
        return world.bounds
    x0, y0, x1, y1 = world.extent()
    pts = [ep.start[:2] for ep in episodes] + [g for ep in episodes for g in ep.goals]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    pad = BOUNDS_HINT_PAD
    return (
        float(min(x0, *xs)) - pad,
        float(min(y0, *ys)) - pad,
        float(max(x1, *xs)) + pad,
        float(max(y1, *ys)) + pad,
    )


def _refuse_map_yaml(data: dict[Any, Any], file: str) -> None:
    """A ROS map YAML given where a scenario file goes (``daac eval map.yaml``) is named as
    one: its keys are not the scenario's, and eight 'unknown key' problems said nothing."""
    if "episodes" not in data and {"image", "resolution"} <= set(data):
        raise DaacInputError(
            "is a ROS map YAML (image, resolution, origin, ...), not a scenario file",
            file=file,
            expected="a scenario file whose world.map names this map, with episodes"
            " (docs/scenarios.md), or the built-in turtlebot3-world / bookstore",
        )


def load_scenario_file(path: str | Path) -> ListedScenario:
    """Load and check a scenario YAML file.

    Raises:
        DaacInputError: on any problem, naming the file, the field and what was expected.
    """
    file = str(path)
    path = Path(path)
    with contextlib.suppress(OSError):
        size = path.stat().st_size
        if size > BIG_FILE_BYTES:  # 10^5 obstacles is ~10 MB of YAML: tens of seconds to parse
            print(
                f"daac: reading {file} ({size / 1e6:.0f} MB of YAML; about 5 s per MB)...",
                file=sys.stderr,
                flush=True,
            )
    data = read_yaml_mapping(
        path, what="scenario file", expected="a mapping with keys name, world, episodes, ..."
    )
    _refuse_map_yaml(data, file)
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as e:
        raise translate(e, file, ScenarioSpec) from None

    robot_kw = spec.robot.model_dump(exclude_none=True) if spec.robot else {}
    robot: RobotConfig = _config(RobotConfig, "robot", robot_kw, file)
    lidar_kw: dict[str, Any] = {}
    if spec.lidar is not None:
        if spec.lidar.beams is not None:
            lidar_kw["beams"] = spec.lidar.beams
        if spec.lidar.fov_deg is not None:
            lidar_kw["fov"] = math.radians(spec.lidar.fov_deg)
        if spec.lidar.range is not None:
            lidar_kw["range_min"], lidar_kw["range_max"] = spec.lidar.range
        if spec.lidar.noise_std is not None:
            lidar_kw["noise_std"] = spec.lidar.noise_std
    lidar: LidarConfig = _config(LidarConfig, "lidar", lidar_kw, file)

    wspec = spec.world or WorldSpec()
    grid = _load_map(wspec.map, path, file) if wspec.map is not None else None
    b = wspec.bounds
    bounds = (b[0], b[1], b[2], b[3]) if b is not None else None
    mapped = tuple(_obstacle(o) for o in wspec.obstacles or ())
    unmapped = tuple(_obstacle(o) for o in wspec.unmapped or ())
    # The world holds both lists (what the lidar sees, what the robot hits); the planner's
    # map (Episode.known_world) only the mapped ones. No unmapped list: no known_world.
    world = World(obstacles=mapped + unmapped, bounds=bounds, grid=grid)
    known = World(obstacles=mapped, bounds=bounds, grid=grid) if unmapped else None
    names = tuple(f"world.obstacles[{k}]" for k in range(len(mapped))) + tuple(
        f"world.unmapped[{k}]" for k in range(len(unmapped))
    )

    starts = [(ep.start[0], ep.start[1], ep.start[2]) for ep in spec.episodes]
    legs = [tuple((g[0], g[1]) for g in ep.goals) for ep in spec.episodes]
    points = [xy for start, goals in zip(starts, legs, strict=True) for xy in (start[:2], *goals)]
    in_shape, clear = _shape_tests(world, np.array(points), np.array(starts)[:, :2])
    episodes, k = [], 0  # k: the next of ``points`` (each start, then its goals)
    for i, (start, goals) in enumerate(zip(starts, legs, strict=True)):
        field, inside, gap = f"episodes[{i}].start", bool(in_shape[k]), float(clear[i])
        _check_point(
            world, start[:2], field, file, robot.radius, names, in_shape=inside, clearance=gap
        )
        for j, goal in enumerate(goals):
            field, inside = f"episodes[{i}].goals[{j}]", bool(in_shape[k + 1 + j])
            _check_point(world, goal, field, file, None, names, in_shape=inside)
            _check_leg(goals[j - 1] if j else start[:2], goal, i, j, file)
        k += 1 + len(goals)
        episodes.append(Episode(world=world, start=start, goals=goals, known_world=known))
    eps = tuple(episodes)

    return ListedScenario(
        name=spec.name,
        max_steps_per_goal=spec.max_steps_per_goal,
        robot=robot,
        lidar=lidar,
        grid=grid,
        max_goals=max(len(ep.goals) for ep in eps),
        bounds_hint=_bounds_hint(world, eps),
        world=world,
        episodes=eps,
        source=file,
    )


# --------------------------------------------------------------------------- dump


def _xy(p: Any) -> FlowList:
    return FlowList(float(v) for v in p)


def _dump_obstacle(o: Obstacle) -> dict[str, Any]:
    if isinstance(o, Circle):
        return {"circle": FlowDict(center=_xy(o.center), radius=float(o.radius))}
    if isinstance(o, Box):
        return {"box": FlowDict(center=_xy(o.center), size=_xy(o.size), yaw=float(o.yaw))}
    if isinstance(o, Polygon):
        return {"polygon": FlowDict(points=FlowList(_xy(p) for p in o.points))}
    if isinstance(o, Wall):
        return {
            "wall": FlowDict(
                {"from": _xy(o.start), "to": _xy(o.end), "thickness": float(o.thickness)}
            )
        }
    raise ValueError(f"cannot write obstacle {o!r} to a scenario file")


def _map_text(scenario: ListedScenario, grid: OccupancyGrid, base_dir: str | Path | None) -> str:
    """How the dumped file names the map: as loaded, or relative to ``base_dir``."""
    if base_dir is None and grid in _MAP_TEXT:
        return _MAP_TEXT[grid]
    if grid.source is None:
        raise ValueError("the scenario's grid has no source file, so no map: path can name it")
    folder = (
        base_dir
        if base_dir is not None
        else (Path(scenario.source).parent if scenario.source else None)
    )
    if folder is None:
        return os.path.abspath(grid.source)
    return Path(os.path.relpath(os.path.abspath(grid.source), os.path.abspath(folder))).as_posix()


def _split_unmapped(
    scenario: ListedScenario,
) -> tuple[tuple[Obstacle, ...], tuple[Obstacle, ...]]:
    """The world's obstacles as (mapped, unmapped): the planner's map (every episode's
    ``known_world``) must be the world without its last few shapes, as files load it."""
    world = scenario.world
    knowns = [ep.known_world for ep in scenario.episodes]
    known = knowns[0] if knowns else None
    for i, k in enumerate(knowns):
        same_map = k is known or (
            k is not None and known is not None and k == known and k.grid is known.grid
        )
        if not same_map:
            raise ValueError(f"episode {i} has its own planner map; a scenario file holds one")
    if known is None:
        return world.obstacles, ()
    n = len(known.obstacles)
    same = known.bounds == world.bounds and known.grid is world.grid
    same = same and known.edges == world.edges
    if not same or world.obstacles[:n] != known.obstacles:
        raise ValueError(
            "the planner's map (known_world) is not the world without some obstacles;"
            " a scenario file cannot express it"
        )
    return world.obstacles[:n], world.obstacles[n:]


def _fov_deg(fov: float) -> float:
    """``fov`` in degrees, rounded when the rounding converts back to the same radians."""
    deg = math.degrees(fov)
    short = round(deg, 9)
    return short if math.radians(short) == fov else deg


def dump_scenario_yaml(scenario: ListedScenario, *, base_dir: str | Path | None = None) -> str:
    """The scenario as scenario-file YAML (what :func:`load_scenario_file` reads).

    The map path is written as the loaded file gave it, or, with ``base_dir``,
    relative to that folder (where the new file will live). Raises ValueError
    for what the format cannot express: episodes in different worlds, a custom
    action table, a grid that was not loaded from a file.
    """
    world = scenario.world
    for i, ep in enumerate(scenario.episodes):
        if ep.world is not world and (ep.world != world or ep.world.grid is not world.grid):
            raise ValueError(f"episode {i} has its own world; a scenario file holds one world")
    mapped, unmapped = _split_unmapped(scenario)
    data: dict[str, Any] = {"name": scenario.name}
    wdata: dict[str, Any] = {}
    if world.bounds is not None:
        wdata["bounds"] = FlowList(float(v) for v in world.bounds)
    grid = world.grid if world.grid is not None else scenario.grid
    if grid is not None:
        wdata["map"] = _map_text(scenario, grid, base_dir)
    if mapped:
        wdata["obstacles"] = [_dump_obstacle(o) for o in mapped]
    if unmapped:
        wdata["unmapped"] = [_dump_obstacle(o) for o in unmapped]
    if wdata:
        data["world"] = wdata
    data["episodes"] = [
        {"start": _xy(ep.start), "goals": FlowList(_xy(g) for g in ep.goals)}
        for ep in scenario.episodes
    ]
    data["max_steps_per_goal"] = int(scenario.max_steps_per_goal)

    robot, default_robot = scenario.robot, RobotConfig()
    if tuple(map(tuple, robot.actions)) != default_robot.actions:
        raise ValueError("a scenario file cannot hold a custom robot action table")
    rdata = {
        k: float(getattr(robot, k))
        for k in ("radius", "dt")
        if getattr(robot, k) != getattr(default_robot, k)
    }
    if rdata:
        data["robot"] = FlowDict(rdata)

    lidar, dl = scenario.lidar, LidarConfig()
    ldata: dict[str, Any] = {}
    if lidar.beams != dl.beams:
        ldata["beams"] = int(lidar.beams)
    if lidar.fov != dl.fov:
        ldata["fov_deg"] = _fov_deg(float(lidar.fov))
    if (lidar.range_min, lidar.range_max) != (dl.range_min, dl.range_max):
        ldata["range"] = FlowList([float(lidar.range_min), float(lidar.range_max)])
    if lidar.noise_std != dl.noise_std:
        ldata["noise_std"] = float(lidar.noise_std)
    if ldata:
        data["lidar"] = FlowDict(ldata)

    description = getattr(scenario, "description", None)
    if description:
        data["description"] = str(description)
    return yaml.dump(data, Dumper=ScenarioDumper, sort_keys=False, allow_unicode=True, width=100)
