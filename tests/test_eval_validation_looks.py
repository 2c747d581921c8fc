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
        _fill(parts, names, sets, maps, 0.98, 0.0, among=v.MAP_SET_NAMES)
        rates = {}
        for n in names:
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


def test_the_twentieth_sets_are_new_seeds_with_the_unmapped_suites() -> None:
    """Session 21's sets: the third sets' sizes on 2300000-5 and the two unmapped map
    suites on 2300011 and 2300014, none used before; the rule splits them in two."""
    earlier = [getattr(v, f"{n.upper()}_SETS") for n in (*BEFORE, *LOOKS, "nineteenth")]
    used = _seeds_to_seventh(*earlier, v.PLANNER_SETS)
    sets = v.TWENTIETH_SETS
    seeds = [s.seed for s in sets.values()]
    assert seeds == [*range(2_300_000, 2_300_006), 2_300_011, 2_300_014]
    assert set(seeds).isdisjoint(used)
    assert [s.episodes for s in sets.values()] == [
        *(s.episodes for s in THIRD_SETS.values()),
        100,
        100,
    ]
    assert all(s.scenario == name for name, s in sets.items())
    rule = v.TWENTIETH_RULE
    assert rule.sets == tuple(sets) and rule.unmapped_sets == v.UNMAPPED_SET_NAMES
    assert rule.other_sets == tuple(THIRD_SETS)


@pytest.mark.parametrize(
    ("unmapped", "other", "shielded", "wins"),
    [
        ((160, 30), (772, 20), (970, 0), True),  # every clause at its bound
        ((159, 30), (772, 20), (970, 0), False),  # the unmapped suites 4.5 points ahead
        ((160, 30), (771, 20), (970, 0), False),  # other sets: one success past 1 point
        ((160, 30), (772, 21), (970, 0), False),  # other sets: one collision past 0.5
        ((160, 30), (772, 20), (969, 0), False),  # shielded: one success past 1 point
        ((160, 30), (772, 20), (970, 1), False),  # shielded: one collision more
        ((200, 0), (800, 0), (1000, 0), True),  # better everywhere
    ],
)
def test_the_unmapped_rule_at_its_bounds_by_episode_counts(
    unmapped: tuple[int, int], other: tuple[int, int], shielded: tuple[int, int], wins: bool
) -> None:
    """The default: the unmapped suites 150 / 40 of 200, the other sets 780 / 16 of 800,
    behind the shield 980 / 0 of 1000."""
    got = v.TWENTIETH_RULE.verdict(
        (_rates(150, 40, 200), _rates(*unmapped, 200)),
        (_rates(780, 16), _rates(*other)),
        (_rates(980, 0, 1000), _rates(*shielded, 1000)),
    )
    assert got is wins


def _fill(
    parts: object,
    names: list[str],
    sets: tuple[str, ...],
    unmapped: dict[str, float],
    other: float,
    collisions: float,
    among: tuple[str, ...] = v.UNMAPPED_SET_NAMES,
) -> None:
    """Canned per-set summaries into ``parts`` (when the run was asked for them): each
    setup's ``unmapped`` success on the sets ``among`` (the unmapped suites), ``other``
    elsewhere."""
    for n in names if isinstance(parts, dict) else ():
        parts[n] = {
            k: {
                "episodes": 100,
                "success_rate": unmapped[n] if k in among else other,
                "collision_rate": collisions,
            }
            for k in sets
        }


def test_the_twentieth_test_pools_the_unmapped_suites_of_the_bare_runs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--twentieth`` on canned per-set runs (no episode runs): the unmapped and other
    sets' rates come from the runs without the shield, the shielded floor from the
    shielded runs, and the verdict is printed."""
    mod = load_script("default_rule")
    calls: list[bool] = []

    def canned(names: list[str], sets: tuple[str, ...], table: object, shield: bool, **kw: object):
        assert table is v.TWENTIETH_SETS and sets == v.TWENTIETH_RULE.sets
        calls.append(shield)
        parts = kw.get("parts")
        assert (parts is None) is shield  # per-set parts only from the bare runs
        unmapped = {"default": 0.7, "new": 0.3 if shield else 0.8}  # shielded must not count
        _fill(parts, names, sets, unmapped, 0.95, 0.02)
        rates = {n: (0.98, 0.0) if shield else (0.9, 0.02) for n in names}
        return rates, dict.fromkeys(names, 4)

    monkeypatch.setattr(mod, "_pooled_table", canned)
    mod._twentieth(["default", "new"])
    out = capsys.readouterr().out
    assert calls == [True, False]
    assert "new without a shield: the unmapped suites 80.0% / 2.0%, the other sets 95.0%" in out
    assert out.strip().splitlines()[-1] == "new against default: replaces it"


@pytest.mark.parametrize(
    ("name", "start", "before"),
    [
        ("twenty_first", 2_400_000, ()),
        ("twenty_second", 2_600_000, ("twenty_first",)),
        ("twenty_third", 2_800_000, ("twenty_first", "twenty_second")),
    ],
)
def test_the_later_unmapped_sets_are_the_twentieth_on_new_seeds_with_its_clauses(
    name: str, start: int, before: tuple[str, ...]
) -> None:
    """Session 21's rule 2 and session 22's look: the twentieth sets' sizes on new seeds
    (START-START+5, START+11 and START+14), none used before (the twentieth's and each
    earlier look's included), judged by rule 1's clauses."""
    earlier = [getattr(v, f"{n.upper()}_SETS") for n in (*BEFORE, *LOOKS, "nineteenth", *before)]
    used = _seeds_to_seventh(*earlier, v.PLANNER_SETS, v.TWENTIETH_SETS)
    sets = getattr(v, f"{name.upper()}_SETS")
    assert [s.seed for s in sets.values()] == [*range(start, start + 6), start + 11, start + 14]
    assert set(s.seed for s in sets.values()).isdisjoint(used)
    assert [(n, s.episodes) for n, s in sets.items()] == [
        (n, s.episodes) for n, s in v.TWENTIETH_SETS.items()
    ]
    assert replace(v.TWENTIETH_RULE, sets=tuple(sets)) == getattr(v, f"{name.upper()}_RULE")


@pytest.mark.parametrize("name", ["twentieth", "twenty_first", "twenty_second", "twenty_third"])
def test_each_unmapped_flag_runs_the_twentieth_code_with_its_rule_and_sets(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--twentieth`` ... ``--twenty-third`` run the twentieth test's code with their own
    rule and sets."""
    import sys

    mod = load_script("default_rule")
    seen: list[object] = []
    monkeypatch.setattr(mod, "_twentieth", lambda setups, *rest: seen.append((setups, *rest)))
    flag = f"--{name.replace('_', '-')}"
    monkeypatch.setattr(sys, "argv", ["default_rule.py", flag, "a", "b"])
    mod.main()
    rule, sets = getattr(v, f"{name.upper()}_RULE"), getattr(v, f"{name.upper()}_SETS")
    assert seen == [(["a", "b"], rule, sets)]


def test_the_twenty_fourth_sets_are_new_and_the_option_rule_asks_both_clauses() -> None:
    """Session 22's rule 3: the twentieth sets' sizes on 2900000-5, 2900011 and 2900014,
    none used before; behind the shield 1 point more pooled success with no more
    collisions, and 3 points more on the unmapped suites."""
    earlier = [getattr(v, f"{n.upper()}_SETS") for n in (*BEFORE, *LOOKS, "nineteenth")]
    later = (v.TWENTY_FIRST_SETS, v.TWENTY_SECOND_SETS, v.TWENTY_THIRD_SETS)
    used = _seeds_to_seventh(*earlier, *later, v.PLANNER_SETS, v.TWENTIETH_SETS)
    sets = v.TWENTY_FOURTH_SETS
    assert [s.seed for s in sets.values()] == [*range(2_900_000, 2_900_006), 2_900_011, 2_900_014]
    assert set(s.seed for s in sets.values()).isdisjoint(used)
    rule = v.TWENTY_FOURTH_RULE
    assert rule.sets == tuple(sets) and rule.unmapped_sets == v.UNMAPPED_SET_NAMES
    base = (0.95, 0.0)
    assert rule.verdict((base, (0.96, 0.0)), ((0.87, 0.0), (0.90, 0.0)))
    assert not rule.verdict((base, (0.955, 0.0)), ((0.87, 0.0), (0.95, 0.0)))  # +0.5 only
    assert not rule.verdict((base, (0.97, 0.001)), ((0.87, 0.0), (0.95, 0.0)))  # a crash
    assert not rule.verdict((base, (0.97, 0.0)), ((0.87, 0.0), (0.89, 0.0)))  # +2 unmapped


def test_the_twenty_fourth_test_judges_the_shielded_runs_only(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--twenty-fourth`` on canned runs: the unmapped rates come from the shielded runs,
    the bare ones decide nothing (a bare collapse still ships)."""
    import sys

    mod = load_script("default_rule")
    calls: list[bool] = []

    def canned(names: list[str], sets: tuple[str, ...], table: object, shield: bool, **kw: object):
        assert table is v.TWENTY_FOURTH_SETS and sets == v.TWENTY_FOURTH_RULE.sets
        calls.append(shield)
        parts = kw.get("parts")
        assert (parts is None) is not shield  # per-set parts from the shielded runs
        _fill(parts, names, sets, {"default": 0.86, "new": 0.95}, 0.97, 0.0)
        shielded = {"default": (0.95, 0.0), "new": (0.97, 0.0)}
        bare = {"default": (0.93, 0.04), "new": (0.5, 0.5)}
        return (shielded if shield else bare), dict.fromkeys(names, 4)

    monkeypatch.setattr(mod, "_pooled_table", canned)
    monkeypatch.setattr(sys, "argv", ["default_rule.py", "--twenty-fourth", "default", "new"])
    mod.main()
    out = capsys.readouterr().out
    assert calls == [True, False]
    assert "new behind the shield: the unmapped suites 95.0% / 0.0%" in out
    assert out.strip().splitlines()[-1] == "new against default behind the shield: ships as a setup"


@pytest.mark.parametrize("flag", ["--twentieth", "--twenty-third", "--twenty-fourth"])
def test_tests_that_run_both_ways_refuse_shield(
    flag: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """They run each setup behind the shield and without it: ``--shield`` is an error."""
    import sys

    mod = load_script("default_rule")
    monkeypatch.setattr(sys, "argv", ["default_rule.py", flag, "--shield", "a", "b"])
    with pytest.raises(SystemExit) as e:
        mod.main()
    assert e.value.code == 2 and "--shield goes with one of" in capsys.readouterr().err
