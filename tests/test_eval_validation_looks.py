"""Sessions 14-17's looks (docs/TRAINING.md "Session 14" to "Session 17"): each one's new
sets and rule, as benchmarks/default_rule.py runs them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from _scripts import load_script
from daac.eval import validation as v
from daac.eval.validation import THIRD_SETS
from test_eval_validation import _seeds_to_seventh

BEFORE = ("eighth", "ninth", "tenth", "eleventh", "twelfth")  # sets older than these looks
LOOKS = ("thirteenth", "fourteenth", "fifteenth", "sixteenth", "seventeenth", "eighteenth")


@pytest.mark.parametrize("name", LOOKS)
def test_each_looks_sets_are_new_seeds_judged_by_the_ninth_clauses(name: str) -> None:
    """The third sets' sizes on seeds no earlier table used (the thirteenth from
    1600000, each later one 100000 on), judged by the ninth rule's clauses."""
    i = LOOKS.index(name)
    sets, rule = getattr(v, f"{name.upper()}_SETS"), getattr(v, f"{name.upper()}_RULE")
    earlier = [getattr(v, f"{n.upper()}_SETS") for n in (*BEFORE, *LOOKS[:i])]
    used = _seeds_to_seventh(*earlier, v.PLANNER_SETS)
    seeds = [s.seed for s in sets.values()]
    first = 1_600_000 + 100_000 * i
    assert seeds == list(range(first, first + 6))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in sets.values()] == [s.episodes for s in THIRD_SETS.values()]
    assert replace(v.NINTH_RULE, sets=tuple(sets)) == rule
    assert load_script("default_rule").POOLED_TESTS[name] == (rule, sets)
