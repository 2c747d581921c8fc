"""Session 13's three looks (docs/TRAINING.md "Session 13"): their sets, grids, tie-breaks
and ``--tune``'s pick, as benchmarks/default_rule.py runs them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from _scripts import load_script
from daac.eval.validation import THIRD_SETS, pick_threshold
from test_eval_validation import _seeds_to_seventh


def test_the_deployed_partner_look_is_new_sets_a_grid_around_c_t_3_and_the_ninth_clauses() -> None:
    from daac.eval.setups import PARTNER_C_T
    from daac.eval.validation import (
        DEPLOYED_C_T_GRID,
        EIGHTH_SETS,
        NINTH_RULE,
        NINTH_SETS,
        PLANNER_SETS,
        TENTH_RULE,
        TENTH_SETS,
    )

    used = _seeds_to_seventh(EIGHTH_SETS, NINTH_SETS, PLANNER_SETS)
    assert [v.seed for v in TENTH_SETS.values()] == list(range(1_300_000, 1_300_006))
    assert {v.seed for v in TENTH_SETS.values()}.isdisjoint(used)
    assert [v.episodes for v in TENTH_SETS.values()] == [v.episodes for v in THIRD_SETS.values()]
    assert replace(NINTH_RULE, sets=tuple(TENTH_SETS)) == TENTH_RULE  # the same clauses
    assert PARTNER_C_T in DEPLOYED_C_T_GRID and DEPLOYED_C_T_GRID == (1.0, 2.0, 3.0, 4.0, 5.0)
    mod = load_script("default_rule")
    got = [mod._setup(n) for n in mod.grid_names("partner:avoid=goal", "ct-deployed")]
    assert [s.c_t for s in got] == list(DEPLOYED_C_T_GRID)
    assert mod.PREFER["ct-deployed"] == PARTNER_C_T  # a tie goes to the training c_T


@pytest.mark.parametrize(
    ("grid", "rates", "chosen"),
    [
        ("ct-deployed", {}, "c_T = 3.0"),  # all tied: the training c_T
        ("ct-deployed", {"c_t=4": (0.905, 0.08)}, "c_T = 4.0"),  # within 1 point, safer
        ("ct-deployed", {"c_t=1": (0.93, 0.2)}, "c_T = 1.0"),  # 3 points better
        ("ct-cautious", {}, "c_T = 7.0"),  # all tied: the training c_T
        ("kd-look", {}, "k_D, c_T = (1.0, 3.0)"),  # all tied: the setup's own point
        ("kd-look", {"k_d=2,c_t=2": (0.91, 0.05)}, "k_D, c_T = (2.0, 2.0)"),
    ],
)
def test_tune_prints_the_point_the_declared_pick_takes(
    grid: str,
    rates: dict[str, tuple[float, float]],
    chosen: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``--tune`` on canned pooled rates (no episode runs): the grid, the tie-break, the print."""
    mod = load_script("default_rule")

    def canned(names: list[str], *args: object, **kw: object) -> tuple[dict, dict]:
        got = {n: next((r for k, r in rates.items() if n.endswith(k)), (0.9, 0.1)) for n in names}
        return got, dict.fromkeys(names, 4)

    monkeypatch.setattr(mod, "_pooled_table", canned)
    mod._tune("partner", grid)
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"chosen: {chosen}"


def test_the_k_d_look_centres_on_the_setups_c_t_and_is_judged_on_new_sets() -> None:
    from daac.eval.setups import PARTNER_C_T, SEEK_K_D
    from daac.eval.validation import (
        EIGHTH_SETS,
        ELEVENTH_RULE,
        ELEVENTH_SETS,
        K_D_LOOK,
        NINTH_RULE,
        NINTH_SETS,
        PLANNER_SETS,
        TENTH_SETS,
        k_d_look_grid,
    )

    used = _seeds_to_seventh(EIGHTH_SETS, NINTH_SETS, TENTH_SETS, PLANNER_SETS)
    assert [v.seed for v in ELEVENTH_SETS.values()] == list(range(1_400_000, 1_400_006))
    assert {v.seed for v in ELEVENTH_SETS.values()}.isdisjoint(used)
    assert replace(NINTH_RULE, sets=tuple(ELEVENTH_SETS)) == ELEVENTH_RULE
    grid = k_d_look_grid(3.0)
    assert grid[0] == (SEEK_K_D, 3.0) and K_D_LOOK[0] == SEEK_K_D  # the setup's point first
    assert sorted(grid) == sorted((k, c) for k in (0.5, 1.0, 2.0) for c in (2.0, 3.0, 4.0))
    trials = dict.fromkeys(grid, (0.9, 0.1))
    assert pick_threshold(trials) == (1.0, 3.0)  # all tied: the setup stays as it is
    mod = load_script("default_rule")
    got = [mod._setup(n) for n in mod.grid_names("partner:avoid=goal", "kd-look")]
    assert [(s.k_d, s.c_t) for s in got] == list(k_d_look_grid(PARTNER_C_T))
    assert {s.avoid_weights for s in got} == {"goal"}
    with pytest.raises(SystemExit, match="without c_t="):
        mod.grid_names("partner:avoid=goal,c_t=4", "kd-look")


def test_the_cautious_partner_look_is_new_sets_and_a_grid_past_its_training_c_t() -> None:
    from daac.agents.config import CAUTIOUS_C_T
    from daac.eval.validation import (
        CAUTIOUS_C_T_GRID,
        EIGHTH_SETS,
        ELEVENTH_SETS,
        NINTH_RULE,
        NINTH_SETS,
        PLANNER_SETS,
        TENTH_SETS,
        TWELFTH_RULE,
        TWELFTH_SETS,
    )

    used = _seeds_to_seventh(EIGHTH_SETS, NINTH_SETS, TENTH_SETS, ELEVENTH_SETS, PLANNER_SETS)
    assert [v.seed for v in TWELFTH_SETS.values()] == list(range(1_500_000, 1_500_006))
    assert {v.seed for v in TWELFTH_SETS.values()}.isdisjoint(used)
    assert replace(NINTH_RULE, sets=tuple(TWELFTH_SETS)) == TWELFTH_RULE
    assert CAUTIOUS_C_T == 7.0 and CAUTIOUS_C_T_GRID == (3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    mod = load_script("default_rule")
    assert mod.PREFER["ct-cautious"] == CAUTIOUS_C_T
    got = [mod._setup(n) for n in mod.grid_names("partner:avoid=goal", "ct-cautious")]
    assert [s.c_t for s in got] == list(CAUTIOUS_C_T_GRID)
