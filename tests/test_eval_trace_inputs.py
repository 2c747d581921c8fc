"""Review 19's malformed traces: `daac render` (via load_trace) refuses each with one
``daac: error: FILE: FIELD: PROBLEM (expected ...)`` line, exit 2, before a picture is
drawn: a traceback before, or a silently wrong picture. Values a recording can hold
(inf clearances and ranges, inf lambda, NaN in a planner's waypoint) still read."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from daac.agents.networks import AvoidNet, GoalNet
from daac.compose import DAAC, Composer, TorchQModel
from daac.errors import DaacInputError
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import run_episodes
from daac.eval.trace import load_trace, save_trace
from daac.sim.builtin import load_scenario
from test_inputs_cli import in_process, one_line_error

Edit = Callable[[dict[str, np.ndarray], dict[str, Any]], None]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained DAAC on three-goals (polygons, three goals), recorded and saved."""
    torch.manual_seed(0)
    pol = ComposedPolicy(Composer(TorchQModel(GoalNet()), TorchQModel(AvoidNet()), DAAC()))
    sc = dataclasses.replace(load_scenario("three-goals"), max_steps_per_goal=30)
    (r,) = run_episodes(sc, pol, episodes=1, record=True)
    return save_trace(r, tmp_path_factory.mktemp("rec") / "daac.npz")


def _edited(src: Path, out: Path, edit: Edit) -> Path:
    """``src`` with its arrays and its JSON meta changed by ``edit``, written to ``out``."""
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k].copy() for k in z.files}
    meta = json.loads(str(raw := data["meta"]))
    edit(data, meta)
    if data["meta"] is raw:  # else the edit wrote its own
        data["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(out, **data)  # type: ignore[arg-type]
    return out


def _set(name: str, row: Any, value: Any) -> Edit:
    return lambda d, m: d[name].__setitem__(row, value)


def _trace(key: str, value: Any) -> Edit:
    return lambda d, m: m["trace"].__setitem__(key, value)


def _put(name: str, value: Callable[[np.ndarray], np.ndarray]) -> Edit:
    return lambda d, m: d.__setitem__(name, value(d[name]))


CASES: list[tuple[str, Edit, str]] = [
    # item 1: tracebacks
    ("lam-strings", _put("last.lam", lambda a: np.array(["a"] * len(a))),
     "last.lam: holds strings (expected real numbers)"),
    ("bounds-2", _trace("bounds", [1, 2]),
     "meta.trace.bounds: [1, 2] (expected null or [xmin, ymin, xmax, ymax]"),
    ("bounds-str", _trace("bounds", "x"), "meta.trace.bounds: 'x' (expected null or"),
    ("params-list", _trace("policy_params", [1]),
     'meta.trace.policy_params: [1] (expected an object of numbers, e.g. {"k_d": 1.0})'),
    ("map-int", _trace("map_source", 5),
     "meta.trace.map_source: 5 (expected null or a map YAML path)"),
    ("meta-list", lambda d, m: d.__setitem__("meta", np.array("[1]")),
     "meta: a JSON list (expected a JSON object)"),
    # item 2: silently wrong pictures
    ("sizes-sum", _put("polygon_sizes", lambda a: a + 1),
     "polygon_sizes: add up to"),
    ("sizes-neg", _put("polygon_sizes", lambda a: np.r_[-4, a[1:-1], a[-1] + a[0] + 4]),
     "polygon_sizes: holds -4 at row 0 (expected vertex counts >= 3, one a polygon)"),
    ("goal-index-big", _set("goal_index", 5, 99),
     "goal_index: holds 99 at row 5 (expected goals reached: 0 to 3)"),
    ("goal-index-neg", _set("goal_index", -1, -1), "goal_index: holds -1 at row"),
    ("goal-index-down", _put("goal_index", lambda a: (np.arange(len(a)) // 5) % 2),
     "goal_index: goes down at row 10 (expected it never goes down)"),
    ("radius-neg", _trace("radius", -1), "meta.trace.radius: -1 (expected a finite number > 0 m)"),
    ("radius-nan", _trace("radius", float("nan")), "meta.trace.radius: nan (expected a finite"),
    ("dt-0", _trace("dt", 0), "meta.trace.dt: 0 (expected a finite number > 0 s)"),
    ("dt-nan", _trace("dt", float("nan")), "meta.trace.dt: nan (expected a finite number > 0 s)"),
    ("range-nan", _trace("range_max", float("nan")), "meta.trace.range_max: nan"),
    ("c-reach-neg", _trace("c_reach", -1), "meta.trace.c_reach: -1"),
    ("index-str", _trace("index", "x"), "meta.trace.index: 'x' (expected an integer >= 0)"),
    ("policy-int", _trace("policy", 5), "meta.trace.policy: 5 (expected a string)"),
    ("angles-nan", _set("angles", 0, np.nan),
     "angles: holds NaN at row 0 (expected finite beam angles (rad))"),
    ("clearance-nan", _set("clearance", 4, np.nan),
     "clearance: holds NaN at row 4 (expected gaps (m), not NaN)"),
    ("scan-nan", _set("scan", (3, 7), np.nan), "scan: holds NaN at row 3, column 7"),
    ("goals-nan", _set("goals", (1, 0), np.nan), "goals: holds NaN at row 1, column 0"),
    ("lam-nan", _set("last.lam", 2, np.nan), "last.lam: holds NaN at row 2 (expected one weight"),
    ("lam-neg", _set("last.lam", 2, -1.0), "last.lam: holds -1 at row 2"),
    ("lam-2d", _put("last.lam", lambda a: np.ones((len(a), 3))), "last.lam: shape ("),
    ("action-neg", _set("action", 0, -1), "action: holds -1 at row 0 (expected action indices"),
    ("lam-complex", _put("last.lam", lambda a: a + 1j), "last.lam: holds complex values"),
    # item 4
    ("format-x", lambda d, m: m.__setitem__("format", "x"),
     "meta.format: unknown trace format 'x' (expected 1, a trace written by"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_malformed_trace_is_one_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, recorded: Path, edit: Edit, needle: str
) -> None:
    bad = _edited(recorded, tmp_path / "bad.npz", edit)
    with pytest.raises(DaacInputError) as e:
        load_trace(bad)
    assert str(e.value).startswith(f"{bad}: "), e.value
    assert needle in str(e.value), e.value
    out = tmp_path / "pics"
    one_line_error(in_process(capsys, "render", str(bad), "--out", str(out)), f"{bad}: {needle}")
    assert not out.exists()  # nothing drawn


def test_what_a_recording_may_hold_still_reads(tmp_path: Path, recorded: Path) -> None:
    """inf: a clearance or a range nothing bounds, lambda of an avoid-only step; NaN: a
    policy array such as a planner's waypoint before its first plan."""

    def edit(d: dict[str, np.ndarray], m: dict[str, Any]) -> None:
        d["clearance"][0] = np.inf
        d["scan"][0, 0] = np.inf
        d["last.lam"][0] = np.inf
        d["last.waypoint"] = np.full((len(d["action"]), 2), np.nan)
        m["trace"]["bounds"] = None

    tr = load_trace(_edited(recorded, tmp_path / "ok.npz", edit)).trace
    assert tr is not None and np.isnan(tr["waypoint"]).all() and np.isinf(tr.clearance[0])
