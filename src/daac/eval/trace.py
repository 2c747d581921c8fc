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
    meta: dict[str, Any] = json.loads(str(data.pop("meta")))
    if meta.get("format") != TRACE_FORMAT:
        raise DaacInputError(f"unknown trace format {meta.get('format')!r}", file=path)
    tm = meta["trace"]
    sizes = data["polygon_sizes"]
    cuts = np.cumsum(sizes)[:-1]
    polygons = list(np.split(data["polygon_points"], cuts)) if len(sizes) else []
    geo = WorldGeometry(
        segments=data["segments"],
        circles=data["circles"],
        polygons=polygons,
        bounds=tuple(tm["bounds"]) if tm["bounds"] is not None else None,
        map_source=tm["map_source"],
        unmapped=_unmapped(tm.get("unmapped", [0, 0]), len(data["circles"]), len(sizes), path),
    )
    trace = Trace(
        **{k: data[k] for k in CORE_ARRAYS},
        goals=data["goals"],
        world=geo,
        policy_data={k[len(_LAST) :]: v for k, v in data.items() if k.startswith(_LAST)},
        policy_params={k: float(v) for k, v in tm.get("policy_params", {}).items()},
        dt=float(tm["dt"]),
        radius=float(tm["radius"]),
        angles=data["angles"],
        range_max=float(tm["range_max"]),
        c_reach=float(tm["c_reach"]),
        scenario=tm["scenario"],
        policy=tm["policy"],
        outcome=tm["outcome"],
        index=int(tm["index"]),
    )
    _check_shapes(trace, path)
    return EpisodeResult.from_dict(meta["result"], trace=trace)


def _check_shapes(tr: Trace, path: Path) -> None:
    """One DaacInputError naming the first array whose shape does not fit the others
    (T decisions: T + 1 poses, scans, goal observations and clearances, T actions,
    rewards and policy rows) or whose poses are not finite; an edited or foreign file
    would otherwise fail deep inside a plot."""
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
    if not np.isfinite(tr.pose).all():
        raise DaacInputError("holds NaN or inf", file=path, field="pose", expected="finite poses")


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
