"""Session 14's rule (docs/TRAINING.md "Session 14"): its clauses, as
benchmarks/default_rule.py runs them (its sets: tests/test_eval_validation_looks.py)."""

from __future__ import annotations


def test_the_thirteenth_rule_takes_either_clause_and_refuses_more_collisions() -> None:
    from daac.eval.validation import THIRTEENTH_RULE as rule

    default = (0.89, 0.10)
    assert rule.verdict(default, (0.92, 0.10), 4, 4)  # (a) +3 points, no more collisions
    assert not rule.verdict(default, (0.92, 0.101), 4, 4)  # more collisions
    assert rule.verdict(default, (0.89, 0.08), 4, 4)  # (c) as good, 2 points safer
    assert not rule.verdict(default, (0.88, 0.08), 4, 4)
    assert rule.verdict(default, (0.88, 0.10), 4, 3)  # (b) fewer members
