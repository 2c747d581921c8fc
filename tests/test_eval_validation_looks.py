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


def test_the_nineteenth_sets_are_new_seeds_and_judge_behind_the_shield() -> None:
    """Session 18's sets follow the eighteenth (2200000-5, never used), and its rule is
    the shielded one, over the map suites the benchmark names."""
    earlier = [getattr(v, f"{n.upper()}_SETS") for n in (*BEFORE, *LOOKS)]
    used = _seeds_to_seventh(*earlier, v.PLANNER_SETS)
    seeds = [s.seed for s in v.NINETEENTH_SETS.values()]
    assert seeds == list(range(2_200_000, 2_200_006))
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in v.NINETEENTH_SETS.values()] == [
        s.episodes for s in THIRD_SETS.values()
    ]
    rule = v.NINETEENTH_RULE
    assert rule.sets == tuple(v.NINETEENTH_SETS)
    assert set(rule.map_sets) <= set(rule.sets) and set(rule.map_sets) == {
        "turtlebot3-world",
        "bookstore",
    }


BASE = ((0.97, 0.0), (0.925, 0.0), (0.946, 0.038))  # shielded, maps, bare: the default's
WIN = ((0.975, 0.0), (0.96, 0.0), (0.946, 0.034))  # the challenger's, a winner


def _judge(
    shielded: tuple[float, float], maps: tuple[float, float], bare: tuple[float, float]
) -> bool:
    return v.NINETEENTH_RULE.verdict((BASE[0], shielded), (BASE[1], maps), (BASE[2], bare))


def test_the_shielded_rule_takes_a_challenger_ahead_on_the_maps_and_no_worse_elsewhere() -> None:
    assert _judge(*WIN)
    assert not v.NINETEENTH_RULE.verdict((BASE[0], BASE[0]), (BASE[1], BASE[1]), (BASE[2], BASE[2]))


@pytest.mark.parametrize(
    ("part", "value", "why"),
    [
        (0, (0.975, 0.00125), "one shielded collision more"),
        (0, (0.965, 0.0), "less shielded success"),
        (1, (0.95, 0.0), "the maps 2.5 points ahead, under 3"),
        (2, (0.935, 0.034), "1.1 points less success without the shield"),
        (2, (0.946, 0.044), "0.6 points more collisions without the shield"),
    ],
)
def test_the_shielded_rule_refuses_a_challenger_short_of_any_clause(
    part: int, value: tuple[float, float], why: str
) -> None:
    args = list(WIN)
    args[part] = value
    assert not _judge(*args), why


def test_the_shielded_rule_accepts_each_clause_at_its_bound() -> None:
    assert _judge((0.97, 0.0), (0.955, 0.0), (0.936, 0.043))


def test_the_nineteenth_test_pools_the_map_suites_of_the_shielded_runs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--nineteenth`` on canned per-set runs (no episode runs): the map suites' pooled
    rates come from the shielded runs only, and the rule's verdict is printed."""
    mod = load_script("default_rule")
    calls: list[bool] = []

    def canned(names: list[str], sets: tuple[str, ...], table: object, shield: bool, **kw: object):
        assert table is v.NINETEENTH_SETS and sets == v.NINETEENTH_RULE.sets
        calls.append(shield)
        parts = kw.get("parts")
        maps = {"default": 0.9, "new": 0.95 if shield else 0.5}  # bare map runs must not count
        rates = {}
        for n in names:
            s = {k: maps[n] if k in v.MAP_SET_NAMES else 0.98 for k in sets}
            if isinstance(parts, dict):
                parts[n] = {
                    k: {"episodes": 100, "success_rate": s[k], "collision_rate": 0.0} for k in sets
                }
            # shielded: new ahead; bare: new 0.5 points behind, inside the floor; swapped,
            # the bare rates would fail the shielded clause (less success) and flip it
            shielded = (0.96 if n == "new" else 0.955, 0.0)
            rates[n] = shielded if shield else (0.935 if n == "new" else 0.94, 0.03)
        return rates, dict.fromkeys(names, 3)

    monkeypatch.setattr(mod, "_pooled_table", canned)
    mod._nineteenth(["default", "new"])
    out = capsys.readouterr().out
    assert calls == [True, False]
    assert "new: the map suites behind the shield 95.0% / 0.0%" in out
    assert out.strip().splitlines()[-1] == "new against default: replaces it"


def _rates(successes: int, collisions: int, episodes: int = 800) -> tuple[float, float]:
    """Pooled rates as :func:`pooled` builds them from episode counts (float rounding
    included), so the bounds below are the bounds a verdict meets."""
    return v.pooled(
        {"s": {"episodes": episodes, "success_rate": successes / episodes,
               "collision_rate": collisions / episodes}}
    )  # fmt: skip


@pytest.mark.parametrize(
    ("shielded", "maps", "bare", "wins"),
    [
        ((776, 0), (194, 0), (749, 34), True),  # every clause at its bound
        ((775, 0), (194, 0), (749, 34), False),  # one shielded success fewer than the default
        ((776, 1), (194, 0), (749, 34), False),  # one shielded collision more
        ((776, 0), (193, 0), (749, 34), False),  # the maps 2.5 points ahead, under 3
        ((776, 0), (194, 0), (748, 34), False),  # bare: one success past the 1-point floor
        ((776, 0), (194, 0), (749, 35), False),  # bare: one collision past the 0.5-point floor
    ],
)
def test_the_shielded_rule_at_its_bounds_by_episode_counts(
    shielded: tuple[int, int], maps: tuple[int, int], bare: tuple[int, int], wins: bool
) -> None:
    """The default: 776 / 0 of 800 shielded, the maps 188 / 0 of 200, bare 757 / 30."""
    rule = v.NINETEENTH_RULE
    got = rule.verdict(
        (_rates(776, 0), _rates(*shielded)),
        (_rates(188, 0, 200), _rates(*maps, 200)),
        (_rates(757, 30), _rates(*bare)),
    )
    assert got is wins
