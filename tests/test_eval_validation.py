"""The validation sets: held out from the benchmark, run as `daac eval` runs them."""

from __future__ import annotations

import pytest

from daac.bench import SUITES
from daac.eval.factory import make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import run_episodes
from daac.eval.validation import (
    DEFAULT_RULE,
    SECOND_RULE,
    SECOND_SETS,
    VALIDATION_SETS,
    mean_success,
    pooled,
    validate,
)


def test_no_validation_set_reuses_a_benchmark_seed() -> None:
    bench = {(s.scenario, s.seed) for s in SUITES.values()}
    for name, v in VALIDATION_SETS.items():
        assert (v.scenario, v.seed) not in bench, name
    seeds = [v.seed for v in VALIDATION_SETS.values()]
    assert len(set(seeds)) == len(seeds)


def test_the_second_sets_are_new_seeds() -> None:
    bench = {(s.scenario, s.seed) for s in SUITES.values()}
    used = {v.seed for v in VALIDATION_SETS.values()} | {s.seed for s in SUITES.values()}
    for name, v in SECOND_SETS.items():
        assert (v.scenario, v.seed) not in bench, name
        assert v.seed not in used, name
    assert len({v.seed for v in SECOND_SETS.values()}) == len(SECOND_SETS)
    assert sum(v.episodes for v in SECOND_SETS.values()) == 620  # as declared
    assert SECOND_RULE.sets == tuple(SECOND_SETS)


def test_pooled_weighs_each_episode() -> None:
    summaries = {
        "a": {"episodes": 10, "success_rate": 1.0, "collision_rate": 0.0},
        "b": {"episodes": 90, "success_rate": 0.5, "collision_rate": 0.2},
    }
    assert pooled(summaries) == pytest.approx((0.55, 0.18))


def test_the_second_rule_needs_the_margin_and_no_more_collisions() -> None:
    assert SECOND_RULE.verdict((0.80, 0.10), (0.83, 0.10))
    assert not SECOND_RULE.verdict((0.80, 0.10), (0.829, 0.05))
    assert not SECOND_RULE.verdict((0.80, 0.10), (0.90, 0.101))


def test_the_default_rule_needs_the_full_margin() -> None:
    assert DEFAULT_RULE.sets == tuple(VALIDATION_SETS)
    assert DEFAULT_RULE.verdict(0.80, 0.85)
    assert not DEFAULT_RULE.verdict(0.80, 0.849)
    assert not DEFAULT_RULE.verdict(0.80, 0.70)


def test_validate_runs_each_set_as_daac_eval_does() -> None:
    policy = make_policy("goal")
    got = validate(policy, ["open-corner"])
    v = VALIDATION_SETS["open-corner"]
    want = summarize(run_episodes(v.scenario, policy, episodes=v.episodes, seed=v.seed))
    timing = {"mean_decision_ms"}  # wall-clock, differs run to run
    same = {k: v for k, v in got["open-corner"].items() if k not in timing}
    assert same == {k: v for k, v in want.items() if k not in timing}
    assert got["open-corner"]["episodes"] == v.episodes
    assert mean_success(got) == pytest.approx(want["success_rate"])
