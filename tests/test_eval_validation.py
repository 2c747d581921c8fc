"""The validation sets: held out from the benchmark, run as `daac eval` runs them."""

from __future__ import annotations

import pytest

from _scripts import load_script
from daac.bench import SUITES
from daac.eval.factory import make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import run_episodes
from daac.eval.validation import (
    C_T_GRID,
    DEFAULT_RULE,
    FIFTH_RULE,
    FIFTH_SETS,
    FOURTH_RULE,
    FOURTH_SETS,
    K_D_C_T_GRID,
    ROOM_RULE,
    ROOM_SETS,
    SECOND_RULE,
    SECOND_SETS,
    SEVENTH_RULE,
    SEVENTH_SETS,
    SIXTH_RULE,
    SIXTH_SETS,
    THIRD_RULE,
    THIRD_SETS,
    VALIDATION_SETS,
    WIDE_GRID,
    ValidationSet,
    falls_early,
    mean_success,
    next_member,
    pick,
    pick_threshold,
    pooled,
    validate,
)


def _seeds_before(*tables: dict[str, ValidationSet]) -> set[int]:
    """Every seed the benchmark and the given earlier validation tables use."""
    return {s.seed for s in SUITES.values()} | {v.seed for tab in tables for v in tab.values()}


def _seeds_to_seventh(*later: dict[str, ValidationSet]) -> set[int]:
    """:func:`_seeds_before` of every table up to the seventh sets, and ``later``."""
    return _seeds_before(
        VALIDATION_SETS,
        SECOND_SETS,
        ROOM_SETS,
        THIRD_SETS,
        FOURTH_SETS,
        FIFTH_SETS,
        SIXTH_SETS,
        SEVENTH_SETS,
        *later,
    )


def test_no_validation_set_reuses_a_benchmark_seed() -> None:
    bench = {(s.scenario, s.seed) for s in SUITES.values()}
    for name, v in VALIDATION_SETS.items():
        assert (v.scenario, v.seed) not in bench, name
    seeds = [v.seed for v in VALIDATION_SETS.values()]
    assert len(set(seeds)) == len(seeds)


def test_the_second_sets_are_new_seeds() -> None:
    bench = {(s.scenario, s.seed) for s in SUITES.values()}
    used = _seeds_before(VALIDATION_SETS)
    for name, v in SECOND_SETS.items():
        assert (v.scenario, v.seed) not in bench, name
        assert v.seed not in used, name
    assert len({v.seed for v in SECOND_SETS.values()}) == len(SECOND_SETS)
    assert sum(v.episodes for v in SECOND_SETS.values()) == 620  # as declared
    assert SECOND_RULE.sets == tuple(SECOND_SETS)


def test_the_room_sets_are_new_noise_draws_of_the_paper_rooms() -> None:
    used = _seeds_before(VALIDATION_SETS, SECOND_SETS)
    assert set(ROOM_SETS) == {"three-goals", "open-corner"}
    for name, v in ROOM_SETS.items():
        assert v.scenario == name and v.episodes == 100, name  # as declared
        assert v.seed not in used, name
    assert ROOM_RULE.sets == tuple(ROOM_SETS)


def test_the_room_rule_needs_a_floor_a_hold_and_a_near_second_test() -> None:
    d_rooms = {"three-goals": 0.60, "open-corner": 1.00}
    near, far = (0.85, 0.11), (0.83, 0.13)
    # 10 points better on one room, no worse on the other, near on the second test
    assert ROOM_RULE.verdict(d_rooms, {"three-goals": 0.70, "open-corner": 1.00}, near, far)
    # under the floor
    assert not ROOM_RULE.verdict(d_rooms, {"three-goals": 0.69, "open-corner": 1.0}, near, far)
    # better on one room, more than 10 points worse on the other
    assert not ROOM_RULE.verdict(d_rooms, {"three-goals": 1.0, "open-corner": 0.89}, near, far)
    # better on the rooms, but more than 3 points behind on the second test's success ...
    better = {"three-goals": 1.0, "open-corner": 1.0}
    assert not ROOM_RULE.verdict(d_rooms, better, near, (0.819, 0.11))
    # ... or more than 2 points more collisions
    assert not ROOM_RULE.verdict(d_rooms, better, near, (0.85, 0.131))
    assert ROOM_RULE.verdict(d_rooms, better, near, (0.82, 0.13))


def test_the_third_sets_are_new_seeds() -> None:
    used = _seeds_before(VALIDATION_SETS, SECOND_SETS, ROOM_SETS)
    assert {v.seed for v in THIRD_SETS.values()}.isdisjoint(used)
    assert len({v.seed for v in THIRD_SETS.values()}) == len(THIRD_SETS)
    assert sum(v.episodes for v in THIRD_SETS.values()) == 800  # as declared
    assert THIRD_SETS["three-goals"].episodes == THIRD_SETS["open-corner"].episodes == 100
    assert THIRD_RULE.sets == tuple(THIRD_SETS)


def test_the_fourth_sets_are_new_seeds_of_the_third_sizes() -> None:
    used = _seeds_before(VALIDATION_SETS, SECOND_SETS, ROOM_SETS, THIRD_SETS)
    assert [v.seed for v in FOURTH_SETS.values()] == list(range(600_000, 600_006))
    assert {v.seed for v in FOURTH_SETS.values()}.isdisjoint(used)
    assert {n: v.episodes for n, v in FOURTH_SETS.items()} == {
        n: v.episodes for n, v in THIRD_SETS.items()
    }
    assert FOURTH_RULE.sets == tuple(FOURTH_SETS)
    assert (FOURTH_RULE.margin, FOURTH_RULE.cheaper) == (THIRD_RULE.margin, THIRD_RULE.cheaper)


def test_the_third_rule_better_or_as_good_and_cheaper() -> None:
    d = (0.85, 0.11)
    assert THIRD_RULE.verdict(d, (0.88, 0.11), 5, 5)  # (a) +3 points
    assert not THIRD_RULE.verdict(d, (0.879, 0.10), 5, 5)
    assert not THIRD_RULE.verdict(d, (0.95, 0.111), 5, 3)  # more collisions: never
    assert THIRD_RULE.verdict(d, (0.84, 0.11), 5, 3)  # (b) cheaper, at most 1 point less
    assert not THIRD_RULE.verdict(d, (0.839, 0.10), 5, 3)
    assert not THIRD_RULE.verdict(d, (0.85, 0.11), 5, 5)  # not cheaper, not better


def test_pick_takes_the_best_and_a_tie_goes_to_the_smaller_ensemble() -> None:
    size = {"e5": 5, "e3": 3, "one": 1}
    assert pick(["e5", "e3"], {"e5": 0.853, "e3": 0.831}, size, 0.01) == "e5"
    assert pick(["e5", "e3"], {"e5": 0.853, "e3": 0.845}, size, 0.01) == "e3"
    assert pick(["e3", "e5"], {"e5": 0.853, "e3": 0.845}, size, 0.01) == "e3"  # not the order
    assert pick(["e5", "one"], {"e5": 0.853, "one": 0.853}, size, 0.0) == "one"
    assert pick(["e5"], {"e5": 0.1}, size, 0.01) == "e5"


def test_next_member_replays_session_8s_selection() -> None:
    """The recorded pooled figures of session 8's run (docs/TRAINING.md) give its pick."""
    singles = {"s0": 0.739, "s1": 0.610, "s2": 0.727, "s3": 0.735, "s4": 0.498}
    singles |= {"s5": 0.718, "s6": 0.713, "s7": 0.684, "s8": 0.769}
    step1 = {n: (s, 0.2) for n, s in singles.items()}
    assert next_member(step1, None, 0.005) == "s8"  # no member yet: the best joins
    step2 = {"s0": (0.848, 0.134), "s1": (0.726, 0.227), "s2": (0.802, 0.132)}
    assert next_member(step2, 0.769, 0.005) == "s0"
    step3 = {"s1": (0.819, 0.152), "s2": (0.855, 0.119), "s7": (0.848, 0.124)}
    assert next_member(step3, 0.848, 0.005) == "s2"
    step4 = {"s1": (0.837, 0.118), "s3": (0.848, 0.135), "s7": (0.848, 0.111)}
    assert next_member(step4, 0.855, 0.005) is None  # the best loses 0.7 points: stop


def test_next_member_near_ties_go_to_fewer_collisions_then_the_first_listed() -> None:
    trials = {"a": (0.850, 0.12), "b": (0.847, 0.10), "c": (0.840, 0.01)}
    assert next_member(trials, 0.80, 0.005) == "b"  # c is 1 point below: not a tie
    assert next_member({"a": (0.85, 0.1), "b": (0.85, 0.1)}, 0.8, 0.005) == "a"
    # the stop looks at the best addition, not the tie-broken one
    assert next_member({"a": (0.856, 0.2), "b": (0.852, 0.1)}, 0.850, 0.005) == "b"
    assert next_member({"a": (0.854, 0.2)}, 0.850, 0.005) is None
    assert next_member({}, 0.5, 0.005) is None


def test_session_8s_deciding_verdicts() -> None:
    """The counts behind session 8's verdicts (docs/TRAINING.md), each decided as reported."""
    rooms_d, rooms_e = (
        {"three-goals": 0.78, "open-corner": 1.0},
        {"three-goals": 1.0, "open-corner": 1.0},
    )
    # the room test: ensemble misses by its 84 against 71 collisions of 620 (2.10 points)
    assert not ROOM_RULE.verdict(rooms_d, rooms_e, (529 / 620, 71 / 620), (515 / 620, 84 / 620))
    # the fourth test: ensemble (3 members) against ensemble5 (5), 800 episodes
    e5, e3 = (673 / 800, 103 / 800), (696 / 800, 84 / 800)
    assert FOURTH_RULE.verdict(e5, e3, 5, 3)  # clause (b): fewer members, as good
    assert not FOURTH_RULE.verdict(e5, e3, 5, 5)  # clause (a) alone: +2.875 < 3 points


def test_the_fifth_sets_are_new_seeds_of_the_third_sizes() -> None:
    used = _seeds_before(VALIDATION_SETS, SECOND_SETS, ROOM_SETS, THIRD_SETS, FOURTH_SETS)
    assert [v.seed for v in FIFTH_SETS.values()] == list(range(700_000, 700_006))
    assert {v.seed for v in FIFTH_SETS.values()}.isdisjoint(used)
    assert {n: (v.scenario, v.episodes) for n, v in FIFTH_SETS.items()} == {
        n: (v.scenario, v.episodes) for n, v in THIRD_SETS.items()
    }
    assert FIFTH_RULE.sets == tuple(FIFTH_SETS)
    assert (FIFTH_RULE.margin, FIFTH_RULE.cheaper) == (THIRD_RULE.margin, THIRD_RULE.cheaper)


def test_pick_threshold_takes_the_best_then_fewer_collisions_then_5() -> None:
    assert C_T_GRID == (3.0, 4.0, 5.0, 6.0, 7.0)
    grid = dict.fromkeys(C_T_GRID, (0.80, 0.10))
    assert pick_threshold(grid, prefer=5.0) == 5.0  # all tied: seek's c_T
    assert pick_threshold(grid) == 3.0  # no preference: the first listed
    assert (
        pick_threshold({**grid, 7.0: (0.811, 0.12)}, prefer=5.0) == 7.0
    )  # more than 1 point better
    assert (
        pick_threshold({**grid, 7.0: (0.81, 0.12)}, prefer=5.0) == 5.0
    )  # within 1 point: collisions
    assert pick_threshold({**grid, 4.0: (0.795, 0.09)}, prefer=5.0) == 4.0  # tied, fewer collisions
    two = {3.0: (0.8, 0.1), 6.0: (0.8, 0.1), 7.0: (0.7, 0.0)}
    assert pick_threshold(two, prefer=5.0) == 3.0  # no 5 among the tied: the smaller


def test_the_second_look_is_new_sets_and_a_k_d_c_t_grid() -> None:
    used = _seeds_before(
        VALIDATION_SETS, SECOND_SETS, ROOM_SETS, THIRD_SETS, FOURTH_SETS, FIFTH_SETS
    )
    assert [v.seed for v in SIXTH_SETS.values()] == list(range(800_000, 800_006))
    assert {v.seed for v in SIXTH_SETS.values()}.isdisjoint(used)
    assert SIXTH_RULE.sets == tuple(SIXTH_SETS)
    assert len(K_D_C_T_GRID) == 8 and K_D_C_T_GRID[0] == (1.0, 7.5)
    trials = dict.fromkeys(K_D_C_T_GRID, (0.5, 0.4))
    assert pick_threshold({**trials, (2.5, 8.0): (0.6, 0.3)}) == (2.5, 8.0)
    assert pick_threshold(trials) == (1.0, 7.5)  # all tied: the first point


def test_the_peng_recipe_is_judged_on_new_sets_with_an_early_fall() -> None:
    used = _seeds_before(
        VALIDATION_SETS, SECOND_SETS, ROOM_SETS, THIRD_SETS, FOURTH_SETS, FIFTH_SETS, SIXTH_SETS
    )
    assert [v.seed for v in SEVENTH_SETS.values()] == list(range(900_000, 900_006))
    assert {v.seed for v in SEVENTH_SETS.values()}.isdisjoint(used)
    assert SEVENTH_RULE.sets == tuple(SEVENTH_SETS)
    assert len(WIDE_GRID) == 14 and WIDE_GRID[0] == (1.0, 3.0) and WIDE_GRID[-1] == (2.5, 9.0)
    # the rule's figures: avoid-seek falls 1.73, the cut members 3.65, 0.54, 0.48
    assert falls_early(4.70, 2.96) and falls_early(7.68, 4.04)
    assert not falls_early(7.16, 6.61) and not falls_early(8.24, 7.76)
    assert falls_early(2.0, 1.0) and not falls_early(2.0, 1.01)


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


@pytest.mark.parametrize(
    "argv",
    [
        ["--shield", "seek"],
        ["--second", "--rooms", "seek"],
        ["--third", "--fourth", "seek"],
        ["--fifth", "--tune", "ct", "seek"],
        ["--tune", "ct", "seek", "ensemble"],
        ["--tune", "wide", "--shield", "seek"],
        ["--tune", "nope", "seek"],
        ["--sixth", "--seventh", "seek"],
        ["--ninth", "--tenth", "seek"],
        ["--tune", "kd-look", "--eleventh", "seek"],
        ["--tune", "ct-cautious", "--twelfth", "seek"],
        ["--tune", "ct-deployed", "--tenth", "seek"],
    ],
)
def test_default_rule_refuses_flags_that_do_not_go_together(argv: list[str]) -> None:
    """benchmarks/default_rule.py: one argparse error (exit 2) before any episode runs."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "default_rule.py"
    res = subprocess.run(
        [sys.executable, str(script), *argv], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2, res.stderr
    assert "error:" in res.stderr and "Traceback" not in res.stderr


def test_default_rule_names_a_setup_with_other_constants() -> None:
    """``SETUP:avoid=W,c_t=4``: the named setup with another network and threshold."""
    from daac.eval.factory import setup_named

    mod = load_script("default_rule")
    seek = setup_named("seek")
    got = mod._setup("seek:avoid=avoid-robust,c_t=4,k_d=0.5")
    assert (got.avoid_weights, got.c_t, got.k_d) == ("avoid-robust", 4.0, 0.5)
    assert (got.d_close, got.goal_weights) == (seek.d_close, seek.goal_weights)
    assert mod._setup("seek:avoid-robust").avoid_weights == "avoid-robust"
    assert mod._setup("seek:c_t=6").c_t == 6.0
    assert mod._setup("seek:avoid-robust,c_t=6").avoid_weights == "avoid-robust"
    assert mod._setup("seek:avoid=runs/k3,d_l=3").d_l == 3.0  # eq. (18)'s clip too
    with pytest.raises(SystemExit, match="c_x=4"):
        mod._setup("seek:c_t=4,c_x=4")
    with pytest.raises(SystemExit, match="'k_d=fast': 'fast' is not a number"):
        mod._setup("seek:c_t=4,k_d=fast")


def test_default_rule_setup_names_take_paths_with_commas() -> None:
    """``SETUP:avoid=W,...``: a part ends only at a ``,`` that starts another key, so W
    may hold commas; a quoted W may hold even ``,c_t=``; a mistyped key or a broken
    quote is one SystemExit naming the part (and the nearest key)."""
    from daac.eval.factory import setup_named

    mod = load_script("default_rule")
    seek = setup_named("seek")
    got = mod._setup("seek:avoid=runs/a,b/model,c_t=4,goal=g,1")
    assert (got.avoid_weights, got.c_t, got.goal_weights) == ("runs/a,b/model", 4.0, "g,1")
    got = mod._setup("seek:runs/a,b,k_d=2")  # the bare form too
    assert (got.avoid_weights, got.k_d, got.c_t) == ("runs/a,b", 2.0, seek.c_t)
    got = mod._setup('seek:avoid="runs/x,c_t=1/m",c_t=3')
    assert (got.avoid_weights, got.c_t) == ("runs/x,c_t=1/m", 3.0)
    assert mod._setup("seek:'w,k_d=2'").avoid_weights == "w,k_d=2"
    assert mod._setup("seek:goal='a,b'").goal_weights == "a,b"
    for bad, message in [
        ("seek:avoid=W,c_x=4", r"'avoid=W,c_x=4': c_x= is not .* \(did you mean c_t=\?\)"),
        ("seek:c_tt=4", r"'c_tt=4': c_tt= is not .*did you mean c_t="),
        ('seek:avoid="runs/x', 'no closing "'),
        ("seek:avoid='a'b,c_t=1", "after the closing quote"),
        ("seek:avoid=,c_t=1", "'avoid=': empty value"),
        ("seek:W,avoid=V", "'avoid=V': avoid given twice"),
        ("seek:c_t=4,c_t=5", "c_t given twice"),
    ]:
        with pytest.raises(SystemExit, match=message):
            mod._setup(bad)


def test_the_partner_second_look_is_new_sets_and_a_grid_below_c_t_3() -> None:
    from daac.eval.setups import PARTNER_C_T
    from daac.eval.validation import EIGHTH_RULE, EIGHTH_SETS, LOW_C_T_GRID, PLANNER_SETS

    used = _seeds_to_seventh(PLANNER_SETS)
    assert [v.seed for v in EIGHTH_SETS.values()] == list(range(1_100_000, 1_100_006))
    assert {v.seed for v in EIGHTH_SETS.values()}.isdisjoint(used)
    assert EIGHTH_RULE.sets == tuple(EIGHTH_SETS)
    assert LOW_C_T_GRID[0] == PARTNER_C_T == 3.0 and min(LOW_C_T_GRID) == 1.0
    trials = dict.fromkeys(LOW_C_T_GRID, (0.9, 0.1))
    assert pick_threshold(trials, prefer=PARTNER_C_T) == 3.0  # all tied: the current c_T
    assert pick_threshold({**trials, 2.0: (0.92, 0.1)}, prefer=PARTNER_C_T) == 2.0


def test_the_d_g_look_is_new_sets_a_grid_down_to_c_reach_and_a_safer_clause() -> None:
    from daac.eval.setups import SEEK_D_G
    from daac.eval.validation import (
        DG_GRID,
        EIGHTH_SETS,
        NINTH_RULE,
        NINTH_SETS,
        PLANNER_SETS,
    )
    from daac.sim.constants import C_REACH

    used = _seeds_to_seventh(EIGHTH_SETS, PLANNER_SETS)
    assert [v.seed for v in NINTH_SETS.values()] == list(range(1_200_000, 1_200_006))
    assert {v.seed for v in NINTH_SETS.values()}.isdisjoint(used)
    assert NINTH_RULE.sets == tuple(NINTH_SETS)
    assert DG_GRID[0] == SEEK_D_G == 1.0 and min(DG_GRID) == C_REACH
    d = (0.90, 0.10)
    assert NINTH_RULE.verdict(d, (0.90, 0.08), 4, 4)  # (c): as much success, -2 points
    assert not NINTH_RULE.verdict(d, (0.90, 0.081), 4, 4)  # -1.9 points: not enough
    assert not NINTH_RULE.verdict(d, (0.899, 0.05), 4, 4)  # less success: never by (c)
    assert NINTH_RULE.verdict(d, (0.93, 0.10), 4, 4)  # (a) still holds
    assert not THIRD_RULE.verdict(d, (0.90, 0.08), 4, 4)  # (c) is off in the older rules


def test_tune_grids_name_the_constant_they_set() -> None:
    from daac.eval.setups import PARTNER_C_T, PARTNER_D_G

    mod = load_script("default_rule")
    got = [mod._setup(n) for n in mod.grid_names("partner", "dg")]
    assert [s.d_close for s in got] == [1.0, 0.75, 0.5, 0.3]
    assert {s.c_t for s in got} == {PARTNER_C_T}  # the partner's c_T, untouched
    got = [mod._setup(n) for n in mod.grid_names("partner:avoid=goal", "ct")]
    assert [s.c_t for s in got] == list(C_T_GRID) and {s.avoid_weights for s in got} == {"goal"}
    assert {s.d_close for s in got} == {PARTNER_D_G} == {0.5}  # session 12's D_g
    pairs = [mod._setup(n) for n in mod.grid_names("seek", "kd-ct")]
    assert [(s.k_d, s.c_t) for s in pairs] == list(K_D_C_T_GRID)


def test_each_pooled_test_flag_runs_its_own_rule_on_its_own_sets() -> None:
    from daac.eval.validation import (
        EIGHTH_RULE,
        EIGHTH_SETS,
        ELEVENTH_RULE,
        ELEVENTH_SETS,
        NINTH_RULE,
        NINTH_SETS,
        TENTH_RULE,
        TENTH_SETS,
        TWELFTH_RULE,
        TWELFTH_SETS,
    )

    mod = load_script("default_rule")
    assert mod.POOLED_TESTS["ninth"] == (NINTH_RULE, NINTH_SETS)
    assert mod.POOLED_TESTS["tenth"] == (TENTH_RULE, TENTH_SETS)
    assert mod.POOLED_TESTS["eleventh"] == (ELEVENTH_RULE, ELEVENTH_SETS)
    assert mod.POOLED_TESTS["twelfth"] == (TWELFTH_RULE, TWELFTH_SETS)
    assert mod.POOLED_TESTS["eighth"] == (EIGHTH_RULE, EIGHTH_SETS)
    assert mod.POOLED_TESTS["seventh"] == (SEVENTH_RULE, SEVENTH_SETS)
    for rule, table in mod.POOLED_TESTS.values():
        assert rule.sets == tuple(table)  # a rule pools exactly the sets it runs
    assert [k for k, (r, _) in mod.POOLED_TESTS.items() if r.safer is not None] == [
        "ninth",
        "tenth",
        "eleventh",
        "twelfth",
        "thirteenth",
        "fourteenth",
        "fifteenth",
        "sixteenth",
        "seventeenth",
        "eighteenth",
    ]
