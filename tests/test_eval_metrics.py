"""Summary metrics, the eval JSON file (schema, atomic write) and trace files."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from _design import DESIGN_EPISODE, DESIGN_SUMMARY
from _policies import Straight
from daac import _io as _atomic
from daac.agents.networks import AvoidNet, GoalNet
from daac.compose import Composer, QDecomposition, TorchQModel
from daac.errors import DaacInputError
from daac.eval.metrics import EPISODE_KEYS, SUMMARY_KEYS, summarize, write_json
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import EpisodeResult, run_episodes
from daac.eval.trace import load_trace, save_trace


def result(
    outcome: str, spl: float = 0.0, steps: int = 10, path: float = 1.0, **kw: object
) -> EpisodeResult:
    base: dict[str, object] = {
        "scenario": "s",
        "index": 0,
        "seed": 0,
        "policy": "p",
        "outcome": outcome,
        "goals_reached": 1 if outcome == "success" else 0,
        "num_goals": 1,
        "steps": steps,
        "path_length": path,
        "spl": spl,
        "shortest": 1.0,
        "min_clearance": 0.5,
        "mean_speed": path / (steps * 0.2),
        "decision_ms": 0.1,
    }
    base.update(kw)
    return EpisodeResult(**base)  # type: ignore[arg-type]


def test_summary_rates_and_means() -> None:
    res = [
        result("success", spl=1.0, steps=10, path=2.0),
        result("success", spl=0.5, steps=20, path=4.0, min_clearance=0.1),
        result("collision", steps=5, path=1.0, min_clearance=-0.01),
        result("timeout", steps=45, path=3.0),
    ]
    s = summarize(res)
    assert set(SUMMARY_KEYS) <= set(s) and set(s) >= DESIGN_SUMMARY
    assert s["episodes"] == 4
    assert (s["success_rate"], s["collision_rate"], s["timeout_rate"]) == (0.5, 0.25, 0.25)
    assert s["spl"] == pytest.approx(0.375)
    assert s["mean_path_length"] == pytest.approx(2.5)
    assert s["mean_steps"] == pytest.approx(20.0)
    assert s["mean_min_clearance"] == pytest.approx((0.5 + 0.1 - 0.01 + 0.5) / 4)
    assert s["mean_decision_ms"] == pytest.approx(0.1)
    assert s["goal_rate"] == pytest.approx(0.5)
    for k in ("success_rate", "collision_rate", "timeout_rate"):
        assert 0.0 <= s[k] <= 1.0


def test_empty_summary() -> None:
    s = summarize([])
    assert s["episodes"] == 0 and math.isnan(s["success_rate"])


def _strict_load(path: Path) -> dict:
    def bad(const: str) -> None:
        raise ValueError(f"non-standard JSON constant {const}")

    return json.loads(path.read_text(), parse_constant=bad)


def test_json_schema(tmp_path: Path) -> None:
    res = [result("success", spl=0.9), result("collision", index=1)]
    out = write_json(tmp_path / "sub" / "eval.json", res, summarize(res))
    doc = _strict_load(out)
    assert set(doc) == {"summary", "episodes"}
    assert set(doc["summary"]) >= DESIGN_SUMMARY
    assert len(doc["episodes"]) == 2
    for ep in doc["episodes"]:
        assert set(ep) >= DESIGN_EPISODE and set(EPISODE_KEYS) <= set(ep)
        assert "trace" not in ep
        assert ep["outcome"] in ("success", "collision", "timeout")
    # an empty run still writes strict JSON (NaN metrics become null)
    empty = _strict_load(write_json(tmp_path / "empty.json", [], summarize([])))
    assert empty["summary"]["success_rate"] is None


def test_json_of_a_real_run(tmp_path: Path) -> None:
    path = tmp_path / "room.yaml"
    path.write_text(
        "name: room\nworld:\n  bounds: [-1, -1, 2, 1]\n"
        "episodes:\n  - start: [0, 0, 0]\n    goals: [[-0.5, 0.5]]\n"
        "lidar: {noise_std: 0.0}\n"
    )
    res = run_episodes(path, Straight(), episodes=3)
    doc = _strict_load(write_json(tmp_path / "out.json", res))
    assert doc["summary"]["collision_rate"] == 1.0 and doc["summary"]["episodes"] == 3
    assert [e["index"] for e in doc["episodes"]] == [0, 1, 2]
    assert all(e["scenario"] == "room" and e["steps"] == 23 for e in doc["episodes"])


@pytest.mark.parametrize("fail", ["dump", "replace"])
def test_json_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fail: str) -> None:
    out = tmp_path / "eval.json"
    out.write_text("old contents")

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full")

    if fail == "dump":
        monkeypatch.setattr(json, "dump", boom)
    else:
        monkeypatch.setattr(_atomic.os, "replace", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        write_json(out, [result("success")])
    assert out.read_text() == "old contents"
    assert [p.name for p in tmp_path.iterdir()] == ["eval.json"]  # no temp file left


def test_trace_round_trip(tmp_path: Path) -> None:
    torch.manual_seed(1)
    pol = ComposedPolicy(
        Composer(TorchQModel(GoalNet()), TorchQModel(AvoidNet()), QDecomposition())
    )
    (r,) = run_episodes("three-goals", pol, episodes=1, record=True)
    assert r.trace is not None
    path = save_trace(r, tmp_path / "t.npz")
    with np.load(path, allow_pickle=False) as z:  # no pickled objects inside
        assert {"pose", "scan", "last.lam", "meta"} <= set(z.files)
    back = load_trace(path)
    assert back.to_dict() == r.to_dict()
    a, b = r.trace, back.trace
    assert b is not None
    for k in ("pose", "action", "scan", "goal", "goal_index", "reward", "clearance", "goals"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert getattr(a, k).dtype == getattr(b, k).dtype
    assert set(a.policy_data) == set(b.policy_data) == {"lam", "v_o", "q_g", "q_o", "q"}
    for k in a.policy_data:
        np.testing.assert_array_equal(a.policy_data[k], b.policy_data[k])
    np.testing.assert_array_equal(a.world.segments, b.world.segments)
    np.testing.assert_array_equal(a.world.circles, b.world.circles)
    assert len(a.world.polygons) == len(b.world.polygons) == 10  # 7 walls + 3 boxes
    assert (b.dt, b.radius, b.c_reach, b.range_max) == (a.dt, a.radius, a.c_reach, a.range_max)
    assert (b.scenario, b.policy, b.outcome) == ("three-goals", "qd", r.outcome)
    world = b.world.to_world()
    np.testing.assert_allclose(world.segments, a.world.segments)


def _edited_trace(src: Path, out: Path, **arrays: np.ndarray) -> Path:
    """``src``'s arrays with ``arrays`` put in their place, written to ``out``."""
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    np.savez_compressed(out, **(data | arrays))
    return out


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: {"pose": d["pose"][:, :2]}, "pose: shape (T, 2)"),
        (lambda d: {"scan": d["scan"][:5]}, "scan: shape (5, 108)"),
        (lambda d: {"last.lam": d["last.lam"][:-1]}, "last.lam: shape"),
        (lambda d: {"goals": d["goals"].reshape(-1)}, "goals: shape"),
        (lambda d: {"pose": np.where(np.arange(len(d["pose"]))[:, None] == 3, np.nan, d["pose"])},
         "pose: holds NaN at row 3, column 0 (expected finite poses)"),
    ],
    ids=["pose-2-columns", "scan-5-rows", "policy-row-short", "goals-flat", "pose-nan"],
)  # fmt: skip
def test_an_edited_trace_is_one_error_naming_the_array(
    tmp_path: Path, edit: Any, needle: str
) -> None:
    """Before, `daac render` failed deep in matplotlib (x and y must have the same first
    dimension) or drew a NaN pose without a word."""
    torch.manual_seed(1)
    pol = ComposedPolicy(
        Composer(TorchQModel(GoalNet()), TorchQModel(AvoidNet()), QDecomposition())
    )
    (r,) = run_episodes("open-corner", pol, episodes=1, record=True)
    src = save_trace(r, tmp_path / "ok.npz")
    load_trace(src)  # the unedited file reads
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    bad = _edited_trace(src, tmp_path / "bad.npz", **edit(data))
    with pytest.raises(DaacInputError) as e:
        load_trace(bad)
    text = str(e.value).replace(f"({len(data['pose'])}, 2)", "(T, 2)")
    assert "bad.npz" in text and needle in text, text


def test_trace_keeps_the_map_source(tmp_path: Path) -> None:
    (r,) = run_episodes("turtlebot3-tour", Straight(), episodes=1, record=True)
    back = load_trace(save_trace(r, tmp_path / "map.npz"))
    assert back.trace is not None and back.trace.world.map_source is not None
    assert back.trace.world.map_source.endswith("map.yaml")
    assert back.trace.world.to_world().grid is not None


def test_save_trace_needs_a_trace(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="record=True"):
        save_trace(result("success"), tmp_path / "x.npz")
    assert not list(tmp_path.iterdir())


def test_trace_world_of_bare_edges_keeps_them() -> None:
    from daac.records import WorldGeometry
    from daac.sim.world import World

    segs = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 1.0, 1.0]])
    no_discs = np.zeros((0, 3))
    back = WorldGeometry.from_world(World.from_arrays(segs, no_discs)).to_world()
    assert back == World.from_arrays(segs, no_discs)
    np.testing.assert_array_equal(back.segments, segs)
    assert WorldGeometry(segments=segs[:1], circles=no_discs).to_world() != back
