"""Sessions 15-17's looks (docs/TRAINING.md "Session 15", "Session 16", "Session 17"):
their new sets and rules, as benchmarks/default_rule.py runs them."""

from __future__ import annotations

from dataclasses import replace

from _scripts import load_script
from daac.eval.validation import THIRD_SETS
from test_eval_validation import _seeds_to_seventh


def test_the_fourteenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import FOURTEENTH_RULE, FOURTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    used = _seeds_to_seventh(*earlier, v.THIRTEENTH_SETS, v.PLANNER_SETS)
    seeds = [s.seed for s in FOURTEENTH_SETS.values()]
    assert seeds == list(range(1_700_000, 1_700_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in FOURTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(FOURTEENTH_SETS)) == FOURTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["fourteenth"] == (FOURTEENTH_RULE, FOURTEENTH_SETS)


def test_the_fifteenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import FIFTEENTH_RULE, FIFTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    used = _seeds_to_seventh(*earlier, v.THIRTEENTH_SETS, v.FOURTEENTH_SETS, v.PLANNER_SETS)
    seeds = [s.seed for s in FIFTEENTH_SETS.values()]
    assert seeds == list(range(1_800_000, 1_800_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in FIFTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(FIFTEENTH_SETS)) == FIFTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["fifteenth"] == (FIFTEENTH_RULE, FIFTEENTH_SETS)


def test_the_sixteenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import SIXTEENTH_RULE, SIXTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    later = (v.THIRTEENTH_SETS, v.FOURTEENTH_SETS, v.FIFTEENTH_SETS, v.PLANNER_SETS)
    used = _seeds_to_seventh(*earlier, *later)
    seeds = [s.seed for s in SIXTEENTH_SETS.values()]
    assert seeds == list(range(1_900_000, 1_900_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in SIXTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(SIXTEENTH_SETS)) == SIXTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["sixteenth"] == (SIXTEENTH_RULE, SIXTEENTH_SETS)


def test_the_seventeenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import SEVENTEENTH_RULE, SEVENTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    later = (v.THIRTEENTH_SETS, v.FOURTEENTH_SETS, v.FIFTEENTH_SETS, v.SIXTEENTH_SETS)
    used = _seeds_to_seventh(*earlier, *later, v.PLANNER_SETS)
    seeds = [s.seed for s in SEVENTEENTH_SETS.values()]
    assert seeds == list(range(2_000_000, 2_000_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in SEVENTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(SEVENTEENTH_SETS)) == SEVENTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["seventeenth"] == (SEVENTEENTH_RULE, SEVENTEENTH_SETS)


def test_the_eighteenth_sets_are_new_seeds_judged_by_the_ninth_clauses() -> None:
    from daac.eval import validation as v
    from daac.eval.validation import EIGHTEENTH_RULE, EIGHTEENTH_SETS

    earlier = (v.EIGHTH_SETS, v.NINTH_SETS, v.TENTH_SETS, v.ELEVENTH_SETS, v.TWELFTH_SETS)
    later = (v.THIRTEENTH_SETS, v.FOURTEENTH_SETS, v.FIFTEENTH_SETS, v.SIXTEENTH_SETS)
    used = _seeds_to_seventh(*earlier, *later, v.SEVENTEENTH_SETS, v.PLANNER_SETS)
    seeds = [s.seed for s in EIGHTEENTH_SETS.values()]
    assert seeds == list(range(2_100_000, 2_100_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in EIGHTEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    assert replace(v.NINTH_RULE, sets=tuple(EIGHTEENTH_SETS)) == EIGHTEENTH_RULE
    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["eighteenth"] == (EIGHTEENTH_RULE, EIGHTEENTH_SETS)
