"""The benchmark: suites, result files and the table."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from _policies import Seeker
from daac.bench import CLUTTERED_SEED, SUITES, Suite, markdown_table, run_bench
from daac.eval.runner import run_episodes
from daac.sim.builtin import load_scenario
from daac.stats import wilson


class Spin(Seeker):
    name = "spin"

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(len(obs["goal"]), 3, dtype=np.int64)


VALIDATION_SEEDS = (200000, 200001)  # benchmarks/ablate_compose.py tunes on these


def test_default_suites() -> None:
    """Every suite runs a built-in scenario the way the module docstring promises.

    A listed suite (the paper's Figs. 8 and 9) repeats each of its episodes equally
    often and is traced; a generated one draws enough episodes for a 95% interval
    narrower than +-14 points, from a seed no tuning run uses, and is not traced.
    """
    kinds = set()
    for s in SUITES.values():
        sc = load_scenario(s.scenario)
        listed = sc.num_episodes
        kinds.add(listed is None)
        if listed is not None:
            assert s.episodes % listed == 0 and s.trace, s.name
        else:
            lo, hi = wilson(s.episodes // 2, s.episodes)
            assert hi - lo < 0.28 and not s.trace, s.name
            assert s.seed not in VALIDATION_SEEDS, s.name
        episodes = run_episodes(sc, Seeker(), episodes=2, seed=s.seed, batch=2)
        assert [r.scenario for r in episodes] == [sc.name] * 2
    assert kinds == {True, False}
    assert SUITES["cluttered"].seed == CLUTTERED_SEED
    assert SUITES["bookstore"].scenario == "bookstore"  # the second real map


def test_run_bench_writes_every_file(tmp_path: Path) -> None:
    room = tmp_path / "room.yaml"
    room.write_text(
        "name: room\nworld:\n  bounds: [-1, -1, 5, 1]\n"
        "episodes:\n  - start: [0, 0, 0]\n    goals: [[3, 0]]\n"
        "max_steps_per_goal: 60\n"
    )
    suites = [
        Suite("room", str(room), episodes=3, seed=0, trace=True),
        Suite("clutter", "cluttered", episodes=4, seed=CLUTTERED_SEED),
    ]
    out = tmp_path / "bench"
    table = run_bench({"seek": Seeker(), "spin": Spin()}, out, suites=suites, progress=False)

    assert set(table) == {"seek", "spin"} and set(table["seek"]) == {"room", "clutter"}
    assert table["seek"]["room"]["success_rate"] == 1.0
    assert table["spin"]["room"]["timeout_rate"] == 1.0
    assert table["seek"]["room"]["episodes"] == 3

    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [(r["policy"], r["suite"]) for r in rows] == [
        ("seek", "room"),
        ("seek", "clutter"),
        ("spin", "room"),
        ("spin", "clutter"),
    ]
    assert float(rows[0]["success_rate"]) == 1.0 and "spl" in rows[0]
    assert float(rows[0]["success_ci_hi"]) == 1.0 and float(rows[0]["collision_ci_lo"]) == 0.0

    doc = json.loads((out / "results.json").read_text())
    assert doc["table"]["spin"]["room"]["timeout_rate"] == 1.0
    assert len(doc["episodes"]["seek"]["clutter"]) == 4
    assert doc["episodes"]["spin"]["room"][0]["policy"] == "spin"
    assert doc["suites"]["clutter"]["seed"] == CLUTTERED_SEED

    md = (out / "results.md").read_text()
    assert md.count("\n") == 4  # header, rule, two policies
    assert "room success" in md and "clutter SPL" in md and "decision ms" in md
    assert "| seek | 100% (44-100) | 0% (0-56) | " in md  # Wilson 95%: 3 of 3, 0 of 3

    assert (out / "success.png").stat().st_size > 1000
    assert (out / "traces" / "room__seek.npz").is_file()
    assert (out / "traces" / "room__spin.npz").is_file()
    assert (out / "traces" / "room.png").is_file()
    assert not list((out / "traces").glob("clutter*"))


def test_every_policy_faces_the_same_generated_episodes(tmp_path: Path) -> None:
    suites = [Suite("clutter", "cluttered", episodes=3, seed=5)]
    run_bench({"a": Seeker(), "b": Spin()}, tmp_path, suites=suites, progress=False)
    doc = json.loads((tmp_path / "results.json").read_text())
    starts = {p: [e["start"] for e in doc["episodes"][p]["clutter"]] for p in ("a", "b")}
    assert starts["a"] == starts["b"]


def test_markdown_table_format() -> None:
    table = {
        "daac": {
            "s": {"success_rate": 0.9, "collision_rate": 0.1, "spl": 0.8, "mean_decision_ms": 0.5}
        }
    }
    md = markdown_table(table, ["s"])
    assert md.splitlines()[0] == "| policy | s success | s collision | s SPL | decision ms |"
    assert md.splitlines()[2] == "| daac | 90% | 10% | 0.80 | 0.500 |"
