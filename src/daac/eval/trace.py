"""Recorded episodes on disk: one ``.npz`` file per episode, so plots never re-simulate.

:func:`save_trace` writes an :class:`~daac.records.EpisodeResult` with its
:class:`~daac.records.Trace` (time series and world geometry) to one file
(``np.savez_compressed``; the scalar metadata is a JSON string stored as a
unicode array, so :func:`load_trace` reads it with ``allow_pickle=False``).
Writes are atomic. The types and their time indexing live in
:mod:`daac.records`.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from daac._io import atomic_open
from daac.errors import DaacInputError
from daac.records import CORE_ARRAYS, EpisodeResult, Trace, WorldGeometry
from daac.runtime.inputs import finite_number, real_number

__all__ = ["TRACE_FORMAT", "Trace", "WorldGeometry", "load_trace", "save_trace"]

TRACE_FORMAT = 1
_LAST = "last."


def save_trace(result: EpisodeResult, path: str | Path) -> Path:
    """Write a recorded episode (result + trace) to ``path`` (.npz), atomically."""
    tr = result.trace
    if tr is None:
        raise ValueError("this result has no trace: run the episodes with record=True")
    geo = tr.world
    sizes = np.array([len(p) for p in geo.polygons], dtype=np.int64)
    points = np.concatenate(geo.polygons) if geo.polygons else np.zeros((0, 2))
    arrays: dict[str, np.ndarray] = {k: np.asarray(getattr(tr, k)) for k in CORE_ARRAYS}
    arrays.update(
        goals=np.asarray(tr.goals, dtype=np.float64).reshape(-1, 2),
        angles=np.asarray(tr.angles, dtype=np.float64),
        segments=geo.segments,
        circles=geo.circles,
        polygon_points=points,
        polygon_sizes=sizes,
    )
    for k, v in tr.policy_data.items():
        arrays[_LAST + k] = np.asarray(v)
    meta = {
        "format": TRACE_FORMAT,
        "result": result.to_dict(),
        "trace": {
            "dt": tr.dt,
            "radius": tr.radius,
            "range_max": tr.range_max,
            "c_reach": tr.c_reach,
            "bounds": list(geo.bounds) if geo.bounds is not None else None,
            "map_source": geo.map_source,
            "unmapped": [int(v) for v in geo.unmapped],
            "scenario": tr.scenario,
            "policy": tr.policy,
            "outcome": tr.outcome,
            "index": tr.index,
            "policy_params": tr.policy_params,
        },
    }
    arrays["meta"] = np.array(json.dumps(meta))
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return path


def load_trace(path: str | Path) -> EpisodeResult:
    """Read a file written by :func:`save_trace`: the EpisodeResult with its ``trace``.

    Raises:
        DaacInputError: naming the file, for anything that is not such a trace.
    """
    expected = "a .npz trace written by `daac eval --record` or `daac demo`"
    p = Path(path)
    if not p.is_file():
        raise DaacInputError("no such recorded episode", file=p, expected=expected)
    if not zipfile.is_zipfile(p):
        raise DaacInputError("not a .npz (zip) file", file=p, expected=expected)
    try:
        return _read_trace(p)
    except DaacInputError:
        raise
    except (
        OSError,
        ValueError,
        KeyError,
        TypeError,
        IndexError,
        EOFError,
        zipfile.BadZipFile,
    ) as e:
        reason = "not a daac trace" if isinstance(e, KeyError) else f"not a readable trace ({e})"
        raise DaacInputError(reason, file=p, expected=expected) from None


def _read_trace(path: Path) -> EpisodeResult:
    with np.load(Path(path), allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta: Any = json.loads(str(data.pop("meta")))
    if not isinstance(meta, dict):
        raise DaacInputError(
            f"a JSON {type(meta).__name__}", file=path, field="meta", expected="a JSON object"
        )
    if meta.get("format") != TRACE_FORMAT:
        raise DaacInputError(
            f"unknown trace format {meta.get('format')!r}",
            file=path,
            field="meta.format",
            expected=f"{TRACE_FORMAT}, a trace written by `daac eval --record` or `daac demo`",
        )
    tm = _field(meta, "trace", dict, "an object", path, "meta.trace")
    _check_numbers(data, path)
    sizes = _polygon_sizes(data["polygon_sizes"], len(data["polygon_points"]), path)
    cuts = np.cumsum(sizes)[:-1]
    polygons = list(np.split(data["polygon_points"], cuts)) if len(sizes) else []
    geo = WorldGeometry(
        segments=data["segments"],
        circles=data["circles"],
        polygons=polygons,
        bounds=_bounds(tm["bounds"], path),
        map_source=_field(tm, "map_source", (str, type(None)), "null or a map YAML path", path),
        unmapped=_unmapped(tm.get("unmapped", [0, 0]), len(data["circles"]), len(sizes), path),
    )
    trace = Trace(
        **{k: data[k] for k in CORE_ARRAYS},
        goals=data["goals"],
        world=geo,
        policy_data={k[len(_LAST) :]: v for k, v in data.items() if k.startswith(_LAST)},
        policy_params=_params(tm.get("policy_params", {}), path),
        dt=_positive(tm, "dt", "s", path),
        radius=_positive(tm, "radius", "m", path),
        angles=data["angles"],
        range_max=_positive(tm, "range_max", "m", path),
        c_reach=_positive(tm, "c_reach", "m", path),
        scenario=_field(tm, "scenario", str, "a string", path),
        policy=_field(tm, "policy", str, "a string", path),
        outcome=_field(tm, "outcome", str, "a string", path),
        index=_index(tm["index"], path),
    )
    _check_shapes(trace, path)
    _check_values(trace, path)
    return EpisodeResult.from_dict(meta["result"], trace=trace)


def _field(
    d: dict[str, Any], key: str, kind: Any, expected: str, path: Path, name: str = ""
) -> Any:
    """``d[key]`` (a KeyError when absent: not a daac trace) if it is a ``kind``, else
    one DaacInputError naming ``name`` (default ``meta.trace.KEY``)."""
    value = d[key]
    if not isinstance(value, kind):
        field = name or "meta.trace." + key
        raise DaacInputError(f"{value!r}", file=path, field=field, expected=expected)
    return value


def _index(value: Any, path: Path) -> int:
    """``meta.trace.index``: the run index, an integer >= 0."""
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise DaacInputError(
            f"{value!r}", file=path, field="meta.trace.index", expected="an integer >= 0"
        )
    return value


def _positive(tm: dict[str, Any], key: str, unit: str, path: Path) -> float:
    """``meta.trace.KEY``: a finite number > 0 (a period or a length), else one error."""
    value = tm[key]
    if not finite_number(value, lo_open=0.0):
        raise DaacInputError(
            f"{value!r}",
            file=path,
            field="meta.trace." + key,
            expected=f"a finite number > 0 {unit}",
        )
    return float(value)


def _bounds(value: Any, path: Path) -> tuple[float, float, float, float] | None:
    """``meta.trace.bounds``: None or four finite numbers with xmin < xmax, ymin < ymax."""
    if value is None:
        return None
    ok = isinstance(value, list) and len(value) == 4 and all(finite_number(v) for v in value)
    if not ok or value[0] >= value[2] or value[1] >= value[3]:
        raise DaacInputError(
            f"{value!r}",
            file=path,
            field="meta.trace.bounds",
            expected="null or [xmin, ymin, xmax, ymax], xmin < xmax and ymin < ymax",
        )
    return (float(value[0]), float(value[1]), float(value[2]), float(value[3]))


def _params(value: Any, path: Path) -> dict[str, float]:
    """``meta.trace.policy_params``: an object of real numbers (the policy's constants)."""
    if not isinstance(value, dict) or not all(real_number(v) for v in value.values()):
        raise DaacInputError(
            f"{value!r}",
            file=path,
            field="meta.trace.policy_params",
            expected='an object of numbers, e.g. {"k_d": 1.0}',
        )
    return {str(k): float(v) for k, v in value.items()}


def _polygon_sizes(sizes: np.ndarray, points: int, path: Path) -> np.ndarray:
    """The vertex count of each polygon: one row each of >= 3, adding up to the
    ``polygon_points`` rows (else the shapes would be cut in the wrong places)."""
    bad = f"shape {sizes.shape}" if sizes.ndim != 1 else _first_bad(sizes, lo=3)
    if bad is not None:
        raise DaacInputError(
            bad, file=path, field="polygon_sizes", expected="vertex counts >= 3, one a polygon"
        )
    if int(sizes.sum()) != points:
        raise DaacInputError(
            f"add up to {int(sizes.sum())}",
            file=path,
            field="polygon_sizes",
            expected=f"{points}, the polygon_points rows",
        )
    return sizes


def _check_shapes(tr: Trace, path: Path) -> None:
    """One DaacInputError naming the first array whose shape does not fit the others
    (T decisions: T + 1 poses, scans, goal observations and clearances, T actions,
    rewards and policy rows); an edited or foreign file would otherwise fail deep inside
    a plot."""
    t, beams = len(tr.action), len(tr.angles)
    want: dict[str, tuple[int | None, ...]] = {
        "pose": (t + 1, 3),
        "action": (t,),
        "scan": (t + 1, beams),
        "goal": (t + 1, 2),
        "goal_index": (t + 1,),
        "reward": (t,),
        "clearance": (t + 1,),
        "goals": (None, 2),
        "segments": (None, 4),
        "circles": (None, 3),
    }
    arrays = {k: getattr(tr, k) for k in (*CORE_ARRAYS, "goals")}
    arrays |= {"segments": tr.world.segments, "circles": tr.world.circles}
    if tr.world.polygons:  # cut by polygon_sizes, checked against its rows
        want["polygon_points"] = (None, 2)
        arrays["polygon_points"] = np.concatenate(tr.world.polygons)
    for k, v in tr.policy_data.items():
        want[_LAST + k], arrays[_LAST + k] = (t, *np.shape(v)[1:]), v
    for name, shape in want.items():
        got = np.shape(arrays[name])
        if len(got) != len(shape) or any(
            w is not None and g != w for g, w in zip(got, shape, strict=True)
        ):
            rows = "one row per decision" if shape[:1] == (t,) else "one row per pose"
            expected = "(" + ", ".join("N" if w is None else str(w) for w in shape) + ")"
            why = "" if None in shape[:1] else f"; {t} decisions: {rows}"
            raise DaacInputError(
                f"shape {got}", file=path, field=name, expected=f"shape {expected}{why}"
            )


_INTEGERS = ("action", "goal_index", "polygon_sizes")
_ARRAYS = (
    *CORE_ARRAYS,
    "goals",
    "angles",
    "segments",
    "circles",
    "polygon_points",
    "polygon_sizes",
)
_KINDS = {"U": "strings", "S": "bytes", "O": "objects", "c": "complex values", "b": "booleans"}


def _check_numbers(data: dict[str, np.ndarray], path: Path) -> None:
    """One DaacInputError naming the first array that does not hold real numbers (a
    policy's ``last.*`` may hold booleans; actions, goal indices and polygon sizes are
    integers): strings fail inside a plot, complex values would be drawn as their real
    part."""
    for name, v in data.items():
        if name not in _ARRAYS and not name.startswith(_LAST):
            continue  # not read
        ints = name in _INTEGERS
        if v.dtype.kind not in ("iu" if ints else "biuf" if name.startswith(_LAST) else "iuf"):
            got = _KINDS.get(v.dtype.kind, f"{v.dtype.name} values")
            raise DaacInputError(
                f"holds {got}",
                file=path,
                field=name,
                expected="integers" if ints else "real numbers",
            )


def _check_values(tr: Trace, path: Path) -> None:
    """One DaacInputError naming the first array holding a value no recording holds,
    which a picture would draw wrongly or not at all: poses, beam angles and the
    world's shapes are finite and discs' radii > 0; scans and clearances are not NaN
    (inf is a range or a gap nothing bounds); actions are >= 0; goal indices count the
    goals reached (0 to K, never going down); ``last.lam`` is one weight >= 0 a
    decision (inf: avoid-only). Other policy arrays may hold NaN (a planner's
    ``waypoint`` before its first plan) and inf."""
    geo, k = tr.world, len(tr.goals)
    points = np.concatenate(geo.polygons) if geo.polygons else np.zeros((0, 2))
    checks: list[tuple[str, str | None, str]] = [
        ("pose", _first_bad(tr.pose), "finite poses"),
        ("angles", _first_bad(tr.angles), "finite beam angles (rad)"),
        ("goals", _first_bad(tr.goals), "finite goal positions (m)"),
        ("segments", _first_bad(geo.segments), "finite edges (m)"),
        ("circles", _first_bad(geo.circles), "finite discs (m)"),
        ("circles", _first_bad(geo.circles[:, 2], lo_open=0, what="radius"), "radii > 0 m"),
        ("polygon_points", _first_bad(points), "finite vertices (m)"),
        ("scan", _first_bad(tr.scan, inf=True), "lidar ranges (m), not NaN"),
        ("clearance", _first_bad(tr.clearance, inf=True), "gaps (m), not NaN"),
        ("action", _first_bad(tr.action, lo=0), "action indices >= 0"),
        ("goal_index", _first_bad(tr.goal_index, lo=0, hi=k), f"goals reached: 0 to {k}"),
    ]
    down = np.flatnonzero(np.diff(tr.goal_index) < 0)
    if len(down):
        checks.append(("goal_index", f"goes down at row {down[0] + 1}", "it never goes down"))
    lam = tr.policy_data.get("lam")
    if lam is not None:
        bad = f"shape {lam.shape}" if lam.ndim != 1 else _first_bad(lam, inf=True, lo=0)
        checks.append((_LAST + "lam", bad, "one weight >= 0 a decision (inf: avoid-only)"))
    for name, problem, expected in checks:
        if problem is not None:
            raise DaacInputError(problem, file=path, field=name, expected=expected)


def _first_bad(
    values: np.ndarray,
    *,
    inf: bool = False,
    lo: float | None = None,
    lo_open: float | None = None,
    hi: float | None = None,
    what: str = "holds",
) -> str | None:
    """Where ``values`` first holds NaN, inf (unless ``inf`` allows it), a value below
    ``lo``, at or below ``lo_open`` or above ``hi``: ``'holds NaN at row 5'``; None if
    nowhere."""
    a = np.asarray(values, dtype=np.float64)
    tests = [np.isnan(a), np.zeros(a.shape, bool) if inf else np.isinf(a)]
    tests += [a < lo] if lo is not None else []
    tests += [a <= lo_open] if lo_open is not None else []
    tests += [a > hi] if hi is not None else []
    for mask in tests:
        if mask.any():
            at = tuple(int(i) for i in np.argwhere(mask)[0])
            where = f"row {at[0]}" + (f", column {at[1]}" if len(at) > 1 else "")
            value = "NaN" if np.isnan(a[at]) else f"{a[at]:g}"
            return f"{what} {value} at {where}"
    return None


def _unmapped(value: Any, discs: int, polygons: int, path: Path) -> tuple[int, int]:
    """The trace's ``unmapped`` counts (absent in older traces: none marked), checked."""
    ok = isinstance(value, list) and len(value) == 2
    ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
    if not ok or value[0] > discs or value[1] > polygons:
        raise DaacInputError(
            f"{value!r}",
            file=path,
            field="meta.trace.unmapped",
            expected=f"[discs <= {discs}, polygons <= {polygons}]",
        )
    return int(value[0]), int(value[1])
