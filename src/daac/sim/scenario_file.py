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
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import types
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

import numpy as np
import yaml
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import ErrorDetails, PydanticCustomError

from daac.errors import DaacInputError, did_you_mean
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.occupancy import OccupancyGrid, load_ros_map
from daac.sim.scenario import Episode, ListedScenario
from daac.sim.world import Box, Circle, Obstacle, Polygon, Wall, World

__all__ = ["dump_scenario_yaml", "load_scenario_file"]

#: Padding (metres) around the world's extent when a file gives no bounds.
BOUNDS_HINT_PAD = 0.5


# --------------------------------------------------------------------------- schema


@dataclass(frozen=True)
class _Expect:
    """Annotation metadata: how to describe a field's expected value to a user."""

    text: str


def _custom(problem: str, expected: str) -> PydanticCustomError:
    """A validation error that keeps our own wording through pydantic."""
    return PydanticCustomError("daac", "{problem}", {"problem": problem, "expected": expected})


Num = Annotated[float, Strict(), AllowInfNan(False)]
Pos = Annotated[Num, Field(gt=0)]
Int = Annotated[int, Strict()]
Point = Annotated[list[Num], Field(min_length=2, max_length=2), _Expect("a point [x, y] in metres")]
Pose = Annotated[
    list[Num],
    Field(min_length=3, max_length=3),
    _Expect("a pose [x, y, yaw] in metres and radians"),
]
Size = Annotated[
    list[Pos], Field(min_length=2, max_length=2), _Expect("[width, height] in metres, both > 0")
]
Bounds = Annotated[
    list[Num],
    Field(min_length=4, max_length=4),
    _Expect("[xmin, ymin, xmax, ymax] in metres, xmin < xmax and ymin < ymax"),
]
Range = Annotated[
    list[Num],
    Field(min_length=2, max_length=2),
    _Expect("[range_min, range_max] in metres"),
]
Text = Annotated[str, Strict(), Field(min_length=1)]


class _Spec(BaseModel):
    """Base of every block: unknown keys are errors, numbers are real finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CircleSpec(_Spec):
    """``circle: {center: [x, y], radius: r}``."""

    center: Point
    radius: Pos


class BoxSpec(_Spec):
    """``box: {center: [x, y], size: [w, h], yaw: 0.0}``."""

    center: Point
    size: Size
    yaw: Num = 0.0


class PolygonSpec(_Spec):
    """``polygon: {points: [[x, y], ...]}``: a simple polygon of at least 3 vertices."""

    points: Annotated[
        list[Point], Field(min_length=3), _Expect("a list of at least 3 points [x, y]")
    ]

    @field_validator("points")
    @classmethod
    def _simple(cls, points: list[list[float]]) -> list[list[float]]:
        expected = "the vertices of a simple polygon, in order"
        xy = np.asarray(points, dtype=np.float64)
        n = len(xy)
        for i in range(n):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue  # adjacent through the closing edge
                if _segments_meet(xy[i], xy[(i + 1) % n], xy[j], xy[(j + 1) % n]):
                    raise _custom(f"edges {i} and {j} cross or touch", expected)
        x, y = xy[:, 0], xy[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        if not area > 1e-12:
            raise _custom("the points enclose no area (they lie on one line)", expected)
        return points


class WallSpec(_Spec):
    """``wall: {from: [x, y], to: [x, y], thickness: 0.1}``."""

    start: Annotated[Point, Field(alias="from")]
    to: Point
    thickness: Pos = 0.1

    @model_validator(mode="after")
    def _long(self) -> WallSpec:
        if self.start == self.to:
            raise _custom("'from' and 'to' are the same point", "a wall of non-zero length")
        return self


_KINDS = ("circle", "box", "polygon", "wall")


class ObstacleSpec(_Spec):
    """One obstacle: a one-key mapping from its kind to its parameters."""

    circle: CircleSpec | None = None
    box: BoxSpec | None = None
    polygon: PolygonSpec | None = None
    wall: WallSpec | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> ObstacleSpec:
        given = [k for k in _KINDS if k in self.model_fields_set]
        if len(given) != 1:
            problem = "no obstacle kind given" if not given else f"{len(given)} kinds given"
            raise _custom(problem, "exactly one of " + ", ".join(_KINDS))
        if getattr(self, given[0]) is None:
            raise _custom(f"{given[0]} has no parameters", _OBSTACLE_EXPECT)
        return self


_OBSTACLE_EXPECT = (
    "a one-key mapping such as {circle: {center: [x, y], radius: r}}, "
    "{box: ...}, {polygon: ...} or {wall: ...}"
)
ObstacleItem = Annotated[ObstacleSpec, _Expect(_OBSTACLE_EXPECT)]


class WorldSpec(_Spec):
    """``world:``: optional bounds, an optional ROS map and inline obstacles."""

    bounds: Bounds | None = None
    map: Text | None = None
    obstacles: list[ObstacleItem] | None = None

    @field_validator("bounds")
    @classmethod
    def _ordered(cls, b: list[float] | None) -> list[float] | None:
        if b is not None and not (b[0] < b[2] and b[1] < b[3]):
            raise _custom(
                f"{b} is an empty rectangle",
                "[xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax",
            )
        return b


class EpisodeSpec(_Spec):
    """One episode: a start pose and goals reached in order."""

    start: Pose
    goals: Annotated[
        list[Point], Field(min_length=1), _Expect("a list of at least one goal [x, y]")
    ]


class RobotSpec(_Spec):
    """Overrides of :class:`RobotConfig` (metres, seconds)."""

    radius: Num | None = None
    dt: Num | None = None


class LidarSpec(_Spec):
    """Overrides of :class:`LidarConfig`; the field of view in degrees."""

    beams: Int | None = None
    fov_deg: Num | None = None
    range: Range | None = None
    noise_std: Num | None = None


class ScenarioSpec(_Spec):
    """A whole scenario file."""

    name: Text
    world: WorldSpec | None = None
    episodes: Annotated[
        list[EpisodeSpec], Field(min_length=1), _Expect("a list of at least one episode")
    ]
    max_steps_per_goal: Annotated[Int, Field(ge=1)] = 500
    robot: RobotSpec | None = None
    lidar: LidarSpec | None = None
    description: Annotated[str, Strict()] | None = None


def _segments_meet(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
    """True if closed segments ab and cd share a point."""

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    def on(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> bool:  # r on segment pq, if collinear
        return bool(min(p[0], q[0]) <= r[0] <= max(p[0], q[0])) and bool(
            min(p[1], q[1]) <= r[1] <= max(p[1], q[1])
        )

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return (
        (o1 == 0 and on(a, b, c))
        or (o2 == 0 and on(a, b, d))
        or (o3 == 0 and on(c, d, a))
        or (o4 == 0 and on(c, d, b))
    )


# --------------------------------------------------------------------------- YAML


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate and non-text keys and reads ``1e-3`` as a number."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[str] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping",
                    node.start_mark,
                    f"the key {key!r} is not text (put it in quotes)",
                    key_node.start_mark,
                )
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping",
                    node.start_mark,
                    f"duplicate key {key!r}",
                    key_node.start_mark,
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 wants a dot in a float (1.0e-3); people write 1e-3. Read it as the number it is.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _read_yaml(path: Path, file: str) -> dict[str, Any]:
    """The file's top-level mapping, or a DaacInputError saying why not."""
    if not path.exists():
        raise DaacInputError("scenario file not found", file=file, expected="a scenario YAML file")
    if not path.is_file():
        raise DaacInputError("is not a file", file=file, expected="a scenario YAML file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise DaacInputError(f"cannot read the file: {e}", file=file) from None
    try:
        data = yaml.load(text, Loader=_Loader)  # _Loader is a SafeLoader
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise DaacInputError(f"invalid YAML{where}: {e.problem or e.context}", file=file) from None
    except yaml.YAMLError as e:
        raise DaacInputError(f"invalid YAML: {e}", file=file) from None
    if data is None:
        raise DaacInputError(
            "the file is empty", file=file, expected="a mapping with keys name, world, episodes"
        )
    if not isinstance(data, dict):
        raise DaacInputError(
            f"the file holds {_show(data)}, not a mapping",
            file=file,
            expected="a mapping with keys name, world, episodes, ...",
        )
    return data


# --------------------------------------------------------------------------- error text


def _path(loc: tuple[int | str, ...]) -> str:
    """A pydantic location as a user reads it: ``episodes[2].goals[0]``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _show(value: Any) -> str:
    """A short description of a YAML value for an error message."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a yes/no value)"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return f"the text {value!r}" if len(value) <= 40 else f"the text {value[:37]!r}..."
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return f"a {type(value).__name__}"


def _unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """Strip Annotated and Optional from a type; return it and the collected metadata."""
    meta: list[Any] = []
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            meta += list(tp.__metadata__)
            tp = get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp, meta
            tp = args[0]
        else:
            return tp, meta


def _resolve(loc: tuple[int | str, ...]) -> tuple[Any, list[Any]]:
    """The schema type at ``loc`` and its metadata, or (None, []) if there is none."""
    tp: Any = ScenarioSpec
    meta: list[Any] = []
    for part in loc:
        tp, more = _unwrap(tp)
        meta += more
        if isinstance(part, str) and isinstance(tp, type) and issubclass(tp, BaseModel):
            fields = {f.alias or name: f for name, f in tp.model_fields.items()}
            if part not in fields:
                return None, []
            tp, meta = fields[part].annotation, list(fields[part].metadata)
        elif isinstance(part, int) and get_origin(tp) is list:
            tp, meta = get_args(tp)[0], []
        else:
            return None, []
    tp, more = _unwrap(tp)
    return tp, meta + more


def _keys(model: Any) -> list[str]:
    """The keys a block accepts, in declaration order."""
    if isinstance(model, type) and issubclass(model, BaseModel):
        return [f.alias or name for name, f in model.model_fields.items()]
    return []


def _describe(err: ErrorDetails) -> tuple[str, str | None, str | None]:
    """(problem, expected, hint) for one pydantic error."""
    kind, loc, value = err["type"], tuple(err["loc"]), err.get("input")
    ctx: dict[str, Any] = dict(err.get("ctx") or {})
    tp, meta = _resolve(loc)
    expect = next((m.text for m in meta if isinstance(m, _Expect)), None)
    if kind == "daac":
        return ctx["problem"], ctx["expected"], None
    if kind == "missing":
        return "required key is missing", expect, None
    if kind == "extra_forbidden":
        parent, _ = _resolve(loc[:-1])
        keys = _keys(parent)
        key = str(loc[-1])
        return f"unknown key '{key}'", "one of " + ", ".join(keys), did_you_mean(key, keys)
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        keys = _keys(tp)
        return f"got {_show(value)}", expect or "a mapping with keys " + ", ".join(keys), None
    if kind in ("list_type", "tuple_type"):
        return f"got {_show(value)}", expect or "a list", None
    if kind in ("float_type", "float_parsing"):
        hint = None
        if isinstance(value, str):
            try:
                float(value)
                hint = "write the number without quotes"
            except ValueError:
                pass
        return f"got {_show(value)}", "a number", hint
    if kind in ("int_type", "int_parsing", "int_from_float"):
        hint = None
        if isinstance(value, float) and value.is_integer():
            hint = f"write {int(value)}, not {value}"
        return f"got {_show(value)}", "a whole number", hint
    if kind in ("string_type", "str_type"):
        scalar = isinstance(value, bool | int | float)
        return f"got {_show(value)}", "text", "put it in quotes" if scalar else None
    if kind == "string_too_short":
        return "is empty", "non-empty text", None
    if kind == "finite_number":
        return f"{value!r} is not a finite number", "a finite number, not NaN or infinity", None
    if kind in ("greater_than", "greater_than_equal"):
        op = ">" if kind == "greater_than" else ">="
        bound = ctx.get("gt", ctx.get("ge"))
        what = "a whole number" if tp is int else "a number"
        return f"{value!r} is not {op} {bound:g}", f"{what} {op} {bound:g}", None
    if kind in ("too_short", "too_long"):
        n = ctx.get("actual_length", len(value) if isinstance(value, list) else "?")
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        fallback = f"{lo} items" if lo == hi else f"at least {lo} items" if lo else f"at most {hi}"
        return f"has {n} item{'s' if n != 1 else ''}", expect or fallback, None
    return err["msg"], expect, None


def _translate(error: ValidationError, file: str) -> DaacInputError:
    """One DaacInputError for a pydantic ValidationError: its most telling problem."""
    errors = error.errors(include_url=False)
    # an unknown key usually explains the rest (a misspelt key is also a missing one)
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    problem, expected, hint = _describe(first)
    if len(errors) > 1:
        others = sorted({_path(tuple(e["loc"])) or "(top level)" for e in errors[1:]})
        more = f"{len(errors) - 1} more problem{'s' if len(errors) > 2 else ''}"
        shown = ", ".join(others[:4]) + (", ..." if len(others) > 4 else "")
        hint = "; ".join(filter(None, [hint, f"{more} ({shown})"]))
    return DaacInputError(
        problem, file=file, field=_path(tuple(first["loc"])) or None, expected=expected, hint=hint
    )


# --------------------------------------------------------------------------- load

# The map path of each loaded grid as the file gave it, for dump_scenario_yaml.
_MAP_TEXT: weakref.WeakKeyDictionary[OccupancyGrid, str] = weakref.WeakKeyDictionary()

_CONFIG_EXPECT = {
    "robot.radius": "a radius > 0 m",
    "robot.dt": "a decision period > 0 s",
    "lidar.beams": "at least 1 beam",
    "lidar.fov_deg": "a field of view in (0, 360] degrees",
    "lidar.range": "[range_min, range_max] with 0 <= range_min < range_max (metres)",
    "lidar.noise_std": "a standard deviation >= 0 m",
}


def _config(cls: type, block: str, kwargs: dict[str, Any], file: str) -> Any:
    """``cls(**kwargs)``, its ValueError re-raised as a DaacInputError naming the field."""
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as e:
        m = re.match(r"(?:robot|lidar)[. ](\w+)", str(e))
        key = m.group(1) if m else ""  # "lidar.fov must ...", "lidar range must ..."
        name = {"fov": "fov_deg"}.get(key, key)
        field = f"{block}.{name}" if f"{block}.{name}" in _CONFIG_EXPECT else block
        raise DaacInputError(
            f"rejected by {cls.__name__}: {e}",
            file=file,
            field=field,
            expected=_CONFIG_EXPECT.get(field),
        ) from None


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


def _check_point(
    world: World, xy: tuple[float, float], field: str, file: str, radius: float | None
) -> None:
    """Raise if ``xy`` is outside the bounds, in a shape or on a map obstacle cell; with a
    ``radius`` (a start), also if the robot disc there would touch an obstacle."""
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
    for k, obstacle in enumerate(world.obstacles):
        if World(obstacles=(obstacle,)).inside_obstacle(pt)[0]:
            kind = type(obstacle).__name__.lower()
            raise DaacInputError(
                f"{here} is inside obstacle world.obstacles[{k}] ({kind})",
                file=file,
                field=field,
                expected="a point in free space",
            )
    if world.grid is not None and world.grid.occupied_at(pt)[0]:
        raise DaacInputError(
            f"{here} is on an occupied or unknown cell of the map (world.map)",
            file=file,
            field=field,
            expected="a point on a free map cell",
        )
    if radius is not None:
        clearance = float(world.clearance(pt)[0])
        if clearance <= radius:
            raise DaacInputError(
                f"the robot disc overlaps an obstacle: clearance {clearance:.3f} m at {here}"
                f" is not more than the robot radius {radius:g} m",
                file=file,
                field=field,
                expected="a start farther than the robot radius from every obstacle",
            )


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


def load_scenario_file(path: str | Path) -> ListedScenario:
    """Load and check a scenario YAML file.

    Raises:
        DaacInputError: on any problem, naming the file, the field and what was expected.
    """
    file = str(path)
    path = Path(path)
    data = _read_yaml(path, file)
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as e:
        raise _translate(e, file) from None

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
    world = World(
        obstacles=tuple(_obstacle(o) for o in wspec.obstacles or ()),
        bounds=tuple(wspec.bounds) if wspec.bounds is not None else None,  # type: ignore[arg-type]
        grid=grid,
    )

    episodes = []
    for i, ep in enumerate(spec.episodes):
        start = (ep.start[0], ep.start[1], ep.start[2])
        goals = tuple((g[0], g[1]) for g in ep.goals)
        _check_point(world, start[:2], f"episodes[{i}].start", file, robot.radius)
        for j, goal in enumerate(goals):
            _check_point(world, goal, f"episodes[{i}].goals[{j}]", file, None)
        episodes.append(Episode(world=world, start=start, goals=goals))
    eps = tuple(episodes)

    extra: dict[str, Any] = {}
    if "description" in {f.name for f in dataclasses.fields(ListedScenario)}:
        extra["description"] = spec.description  # pragma: no cover - if the field is added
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
        **extra,
    )


# --------------------------------------------------------------------------- dump


class _FlowList(list):  # type: ignore[type-arg]
    """A list written in flow style: ``[1.0, 2.0]``."""


class _FlowDict(dict):  # type: ignore[type-arg]
    """A mapping written in flow style: ``{center: [0, 0], radius: 1}``."""


class _Dumper(yaml.SafeDumper):
    """SafeDumper with flow-style points and obstacle parameters, lists indented."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


_Dumper.add_representer(
    _FlowList, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True)
)
_Dumper.add_representer(
    _FlowDict, lambda d, v: d.represent_mapping("tag:yaml.org,2002:map", v, flow_style=True)
)


def _xy(p: Any) -> _FlowList:
    return _FlowList(float(v) for v in p)


def _dump_obstacle(o: Obstacle) -> dict[str, Any]:
    if isinstance(o, Circle):
        return {"circle": _FlowDict(center=_xy(o.center), radius=float(o.radius))}
    if isinstance(o, Box):
        return {"box": _FlowDict(center=_xy(o.center), size=_xy(o.size), yaw=float(o.yaw))}
    if isinstance(o, Polygon):
        return {"polygon": _FlowDict(points=_FlowList(_xy(p) for p in o.points))}
    if isinstance(o, Wall):
        return {
            "wall": _FlowDict(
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
    data: dict[str, Any] = {"name": scenario.name}
    wdata: dict[str, Any] = {}
    if world.bounds is not None:
        wdata["bounds"] = _FlowList(float(v) for v in world.bounds)
    grid = world.grid if world.grid is not None else scenario.grid
    if grid is not None:
        wdata["map"] = _map_text(scenario, grid, base_dir)
    if world.obstacles:
        wdata["obstacles"] = [_dump_obstacle(o) for o in world.obstacles]
    if wdata:
        data["world"] = wdata
    data["episodes"] = [
        {"start": _xy(ep.start), "goals": _FlowList(_xy(g) for g in ep.goals)}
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
        data["robot"] = _FlowDict(rdata)

    lidar, dl = scenario.lidar, LidarConfig()
    ldata: dict[str, Any] = {}
    if lidar.beams != dl.beams:
        ldata["beams"] = int(lidar.beams)
    if lidar.fov != dl.fov:
        ldata["fov_deg"] = _fov_deg(float(lidar.fov))
    if (lidar.range_min, lidar.range_max) != (dl.range_min, dl.range_max):
        ldata["range"] = _FlowList([float(lidar.range_min), float(lidar.range_max)])
    if lidar.noise_std != dl.noise_std:
        ldata["noise_std"] = float(lidar.noise_std)
    if ldata:
        data["lidar"] = _FlowDict(ldata)

    description = getattr(scenario, "description", None)
    if description:
        data["description"] = str(description)
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100)
