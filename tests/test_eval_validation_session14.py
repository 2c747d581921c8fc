"""Session 14's two looks (docs/TRAINING.md "Session 14"): their new sets and rule, as
benchmarks/default_rule.py runs them."""

from __future__ import annotations

from dataclasses import replace

from _scripts import load_script
from daac.eval.validation import THIRD_SETS
from test_eval_validation import _seeds_to_seventh


def test_the_thirteenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import THIRTEENTH_RULE, THIRTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    used = _seeds_to_seventh(*earlier, v.PLANNER_SETS)
    seeds = [s.seed for s in THIRTEENTH_SETS.values()]
    assert seeds == list(range(1_600_000, 1_600_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in THIRTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(THIRTEENTH_SETS)) == THIRTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["thirteenth"] == (THIRTEENTH_RULE, THIRTEENTH_SETS)


def test_the_thirteenth_rule_takes_either_clause_and_refuses_more_collisions() -> None:
    from daac.eval.validation import THIRTEENTH_RULE as rule

    default = (0.89, 0.10)
    assert rule.verdict(default, (0.92, 0.10), 4, 4)  # (a) +3 points, no more collisions
    assert not rule.verdict(default, (0.92, 0.101), 4, 4)  # more collisions
    assert rule.verdict(default, (0.89, 0.08), 4, 4)  # (c) as good, 2 points safer
    assert not rule.verdict(default, (0.88, 0.08), 4, 4)
    assert rule.verdict(default, (0.88, 0.10), 4, 3)  # (b) fewer members
