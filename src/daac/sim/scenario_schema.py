"""The schema of scenario files (pydantic): what each key holds, and its limits.

See :mod:`daac.sim.scenario_file` for the format. Every number is a real,
finite number within a stated range: coordinates within +-COORD_MAX metres,
at most MAX_STEPS_PER_GOAL steps per goal, at most MAX_BEAMS lidar beams
(checked here, before anything is allocated). The scenario name is used in
output file names (``daac eval --record``), so it must be a plain file-name
part: no folder separators, no ``..``, no control characters.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Annotated

import numpy as np
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    field_validator,
    model_validator,
)

from daac._schema_errors import Expect, custom_error
from daac.sim import constants as C

#: Largest |x| or |y| of any point, metres (daac.sim.constants.COORD_MAX).
COORD_MAX = C.COORD_MAX
#: Most decisions allowed per goal (at dt = 0.2 s, about 5.5 hours).
MAX_STEPS_PER_GOAL = 100_000
#: Most lidar beams (real 2-D lidars have a few hundred to ~2 000).
MAX_BEAMS = 4096
#: Longest lidar range, metres.
MAX_LIDAR_RANGE = 1000.0
#: Largest robot radius, metres.
MAX_ROBOT_RADIUS = 10.0
#: Longest decision period, seconds: the networks and DWA act every dt = 0.2 s
#: (Table 1); one action held for more than a second is no longer reactive control.
MAX_DT = 1.0
#: A name usable as a file-name part: letters, digits, '.', '_', '-', '+', '@', ',' and
#: spaces; not starting with '.' or '-' (so never '.', '..' or a hidden file).
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.,+@ -]{0,99}$")
NAME_EXPECT = (
    "text of at most 100 letters, digits, spaces and . _ - + @ , (it names output files),"
    " without '/' and not starting with '.' or '-'"
)


def check_name(name: str) -> str:
    """``name`` if it is a safe file-name part (see NAME_PATTERN), else a validation error."""
    if not NAME_PATTERN.match(name):
        raise custom_error(f"{name!r} cannot be used in a file name", NAME_EXPECT)
    return name


Num = Annotated[float, Strict(), AllowInfNan(False)]
COORD_EXPECT = f"a number in [-{COORD_MAX:g}, {COORD_MAX:g}] m"
Coord = Annotated[Num, Field(ge=-COORD_MAX, le=COORD_MAX), Expect(COORD_EXPECT)]
Pos = Annotated[Num, Field(gt=0, le=2 * COORD_MAX)]
Int = Annotated[int, Strict()]
Point = Annotated[
    list[Coord], Field(min_length=2, max_length=2), Expect("a point [x, y] in metres")
]
Pose = Annotated[
    list[Coord],
    Field(min_length=3, max_length=3),
    Expect(
        "a pose [x, y, yaw] in metres and radians",
        # the yaw shares the coordinates' bound (any finite angle is a heading), in radians
        items=(COORD_EXPECT, COORD_EXPECT, f"a yaw in [-{COORD_MAX:g}, {COORD_MAX:g}] rad"),
    ),
]
Size = Annotated[
    list[Pos], Field(min_length=2, max_length=2), Expect("[width, height] in metres, both > 0")
]
Bounds = Annotated[
    list[Coord],
    Field(min_length=4, max_length=4),
    Expect("[xmin, ymin, xmax, ymax] in metres, xmin < xmax and ymin < ymax"),
]
Range = Annotated[
    list[Num],
    Field(min_length=2, max_length=2),
    Expect("[range_min, range_max] in metres"),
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
        list[Point], Field(min_length=3), Expect("a list of at least 3 points [x, y]")
    ]

    @field_validator("points")
    @classmethod
    def _simple(cls, points: list[list[float]]) -> list[list[float]]:
        expected = "the vertices of a simple polygon, in order"
        xy = np.asarray(points, dtype=np.float64)
        crossing = first_crossing(xy)
        if crossing is not None:
            raise custom_error(f"edges {crossing[0]} and {crossing[1]} cross or touch", expected)
        x, y = xy[:, 0], xy[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        if not area > 1e-12:
            raise custom_error("the points enclose no area (they lie on one line)", expected)
        return points


class WallSpec(_Spec):
    """``wall: {from: [x, y], to: [x, y], thickness: 0.1}``."""

    start: Annotated[Point, Field(alias="from")]
    to: Point
    thickness: Pos = 0.1

    @model_validator(mode="after")
    def _long(self) -> WallSpec:
        if self.start == self.to:
            raise custom_error("'from' and 'to' are the same point", "a wall of non-zero length")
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
            raise custom_error(problem, "exactly one of " + ", ".join(_KINDS))
        if getattr(self, given[0]) is None:
            raise custom_error(f"{given[0]} has no parameters", _OBSTACLE_EXPECT)
        return self


_OBSTACLE_EXPECT = (
    "a one-key mapping such as {circle: {center: [x, y], radius: r}}, "
    "{box: ...}, {polygon: ...} or {wall: ...}"
)
ObstacleItem = Annotated[ObstacleSpec, Expect(_OBSTACLE_EXPECT)]


class WorldSpec(_Spec):
    """``world:``: optional bounds, an optional ROS map, inline obstacles and unmapped ones
    (in the world, not on the map a global planner plans on)."""

    bounds: Bounds | None = None
    map: Text | None = None
    obstacles: list[ObstacleItem] | None = None
    unmapped: list[ObstacleItem] | None = None

    @field_validator("bounds")
    @classmethod
    def _ordered(cls, b: list[float] | None) -> list[float] | None:
        if b is not None and not (b[0] < b[2] and b[1] < b[3]):
            raise custom_error(
                f"{b} is an empty rectangle",
                "[xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax",
            )
        return b


class EpisodeSpec(_Spec):
    """One episode: a start pose and goals reached in order."""

    start: Pose
    goals: Annotated[list[Point], Field(min_length=1), Expect("a list of at least one goal [x, y]")]


class RobotSpec(_Spec):
    """Overrides of :class:`RobotConfig` (metres, seconds)."""

    radius: (
        Annotated[
            Num,
            Field(gt=0, le=MAX_ROBOT_RADIUS),
            Expect(f"a radius in (0, {MAX_ROBOT_RADIUS:g}] m"),
        ]
        | None
    ) = None
    dt: (
        Annotated[Num, Field(gt=0, le=MAX_DT), Expect(f"a decision period in (0, {MAX_DT:g}] s")]
        | None
    ) = None


class LidarSpec(_Spec):
    """Overrides of :class:`LidarConfig`; the field of view in degrees."""

    beams: (
        Annotated[
            Int, Field(ge=1, le=MAX_BEAMS), Expect(f"a whole number of beams in 1..{MAX_BEAMS}")
        ]
        | None
    ) = None
    fov_deg: (
        Annotated[Num, Field(gt=0, le=360), Expect("a field of view in (0, 360] degrees")] | None
    ) = None
    range: Range | None = None
    noise_std: (
        Annotated[Num, Field(ge=0, le=1), Expect("a standard deviation in [0, 1] m")] | None
    ) = None

    @field_validator("range")
    @classmethod
    def _ordered(cls, r: list[float] | None) -> list[float] | None:
        if r is not None and not 0 <= r[0] < r[1] <= MAX_LIDAR_RANGE:
            raise custom_error(
                f"{r} is not an ordered range",
                f"[range_min, range_max] with 0 <= range_min < range_max <= {MAX_LIDAR_RANGE:g} m",
            )
        return r


class ScenarioSpec(_Spec):
    """A whole scenario file."""

    name: Annotated[Text, Expect(NAME_EXPECT)]
    world: WorldSpec | None = None
    episodes: Annotated[
        list[EpisodeSpec], Field(min_length=1), Expect("a list of at least one episode")
    ]
    max_steps_per_goal: Annotated[
        Int,
        Field(ge=1, le=MAX_STEPS_PER_GOAL),
        Expect(f"a whole number of steps in 1..{MAX_STEPS_PER_GOAL}"),
    ] = 500
    robot: RobotSpec | None = None
    lidar: LidarSpec | None = None
    description: Annotated[str, Strict()] | None = None

    @field_validator("name")
    @classmethod
    def _file_safe(cls, name: str) -> str:
        return check_name(name)


#: Edge pairs tested at once by :func:`first_crossing` (a few 32 MB temporary arrays).
_PAIRS_AT_ONCE = 2**22


def first_crossing(xy: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of non-adjacent edges of the closed polygon ``xy``
    (N, 2) that cross or touch, or None. Edge i runs from point i to point i + 1.

    Only edges whose bounding boxes overlap can meet: a sweep over x (edges sorted by
    their lowest x) lists those pairs, and numpy tests them in blocks. An outline's
    edges are short, so that is about N pairs, not N^2 / 2 (a 10^4-point polygon took
    minutes to load when every pair was tested in Python).
    """
    n = len(xy)
    ends = np.roll(xy, -1, axis=0)
    lo, hi = np.minimum(xy, ends), np.maximum(xy, ends)
    order = np.argsort(lo[:, 0], kind="stable")
    stop = np.searchsorted(lo[order, 0], hi[order, 0], side="right")  # x overlaps end here
    best = None
    for k, m in _sweep_pairs(stop - np.arange(n) - 1):
        e, f = order[k], order[m]
        i, j = np.minimum(e, f), np.maximum(e, f)
        keep = (j - i >= 2) & ~((i == 0) & (j == n - 1))  # edges 0 and n - 1 share point 0
        keep &= (lo[i, 1] <= hi[j, 1]) & (lo[j, 1] <= hi[i, 1])
        i, j = i[keep], j[keep]
        meet = segments_meet_many(xy[i], ends[i], xy[j], ends[j])
        if meet.any():
            key = int((i[meet] * n + j[meet]).min())
            best = key if best is None else min(best, key)
    return None if best is None else (best // n, best % n)


def _sweep_pairs(counts: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Blocks of at most _PAIRS_AT_ONCE pairs (k, k + 1 + o), o < counts[k]: each sorted
    edge k with the ``counts[k]`` edges after it."""
    total = np.cumsum(counts)
    pairs = int(total[-1]) if len(total) else 0
    for done in range(0, pairs, _PAIRS_AT_ONCE):
        p = np.arange(done, min(done + _PAIRS_AT_ONCE, pairs))
        k = np.searchsorted(total, p, side="right")
        yield k, k + 1 + p - (total[k] - counts[k])


def segments_meet_many(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Does closed segment ab share a point with segment cd? :func:`segments_meet` over
    arrays of points (..., 2) that broadcast together; the answer has their shape."""

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    def on(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:  # r on pq, if collinear
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        return np.all((lo <= r) & (r <= hi), axis=-1)

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    touch = (o1 == 0) & on(a, b, c) | (o2 == 0) & on(a, b, d)
    return cross | touch | (o3 == 0) & on(c, d, a) | (o4 == 0) & on(c, d, b)


def segments_meet(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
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
