"""Session 10's eq. (16) threshold behind the global planner: ``Setup.planner_c_t``, how
every path that builds a planner policy applies it, and ``PLANNER_RULE``."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from _scripts import load_script
from daac.eval import setups as setups_mod
from daac.eval.factory import make_policy, policy_for_row, setup_named
from daac.eval.validation import PLANNER_C_T_GRID, PLANNER_RULE, PLANNER_SETS

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "default_rule.py"


def _c_t(policy: object) -> float:
    """eq. (16)'s c_T of the composed policy inside ``policy`` (planner / shield wrappers)."""
    while hasattr(policy, "inner"):
        policy = policy.inner
    return float(policy.composer.rule.c_t)  # type: ignore[attr-defined]


def test_behind_planner_swaps_only_the_threshold() -> None:
    ens = setup_named("ensemble")
    assert ens.planner_c_t is None and ens.behind_planner() is ens
    moved = dataclasses.replace(ens, planner_c_t=2.0)
    assert moved.behind_planner() == dataclasses.replace(ens, c_t=2.0, planner_c_t=2.0)


DEFAULT_C_T = setups_mod.SETUPS[setups_mod.DEFAULT_SETUP].c_t  # 3 (partner-crops)


@pytest.fixture
def planner_c_t_2(monkeypatch: pytest.MonkeyPatch) -> str:
    """The shipped `ensemble` setup and the default one with planner_c_t 2, under their
    own names."""
    for name in {"ensemble", setups_mod.DEFAULT_SETUP}:
        moved = dataclasses.replace(setups_mod.SETUPS[name], planner_c_t=2.0)
        monkeypatch.setitem(setups_mod.SETUPS, name, moved)
    return "ensemble"


def test_make_policy_uses_planner_c_t_only_behind_the_planner(planner_c_t_2: str) -> None:
    assert _c_t(make_policy("daac", setup=planner_c_t_2)) == 5.0
    planned = make_policy("daac", setup=planner_c_t_2, planner="astar")
    assert _c_t(planned) == 2.0
    assert planned.inner.setup == "ensemble"  # type: ignore[attr-defined]  # provenance kept
    shielded = make_policy(
        "daac", setup=planner_c_t_2, planner="astar", shield=True, shield_actions="spin-stop"
    )
    assert _c_t(shielded) == 2.0
    composed = shielded
    while hasattr(composed, "inner"):
        composed = composed.inner
    assert composed.setup == "ensemble"  # type: ignore[attr-defined]  # through the shield too


def test_bench_rows_use_planner_c_t_only_behind_the_planner(planner_c_t_2: str) -> None:
    assert _c_t(policy_for_row("daac")) == DEFAULT_C_T
    assert _c_t(policy_for_row("daac+shield-spin-stop")) == DEFAULT_C_T
    assert _c_t(policy_for_row("daac-ensemble")) == 5.0
    for row in ("daac+planner", "daac+planner+shield", "daac+planner+shield-spin-stop"):
        policy = policy_for_row(row)
        assert _c_t(policy) == 2.0, row
        assert policy.name == row
    for row in ("daac-ensemble+planner", "daac-ensemble+planner+shield-spin-stop"):
        named = policy_for_row(row)
        assert _c_t(named) == 2.0 and named.name == row


def test_cli_c_t_holds_behind_the_planner_and_planner_c_t_sets_it() -> None:
    from daac.cli import _setup_from_args, build_parser

    def setup(*extra: str) -> setups_mod.Setup:
        args = build_parser().parse_args(["eval", "cluttered", "--policy", "daac", *extra])
        return _setup_from_args(args)

    assert setup().planner_c_t == setups_mod.SETUPS[setups_mod.DEFAULT_SETUP].planner_c_t
    assert setup("--planner-c-t", "2").behind_planner().c_t == 2.0
    assert setup("--planner-c-t", "2").c_t == DEFAULT_C_T
    assert setup("--setup", "ensemble", "--planner-c-t", "3").c_t == 5.0
    assert setup("--c-t", "4").behind_planner().c_t == 4.0
    assert setup("--c-t", "4", "--planner-c-t", "2").behind_planner().c_t == 2.0


def _rates(*pairs: tuple[float, float]) -> dict[float, tuple[float, float]]:
    return dict(zip(PLANNER_C_T_GRID, pairs, strict=True))


def test_planner_rule_takes_a_lower_threshold_only_with_the_margin() -> None:
    bare = _rates((0.8, 0.10), (0.8, 0.10), (0.8, 0.11), (0.8, 0.12), (0.8, 0.20))
    # c_T 2 is best behind the shield, 4 points up, and its bare collisions are within 2
    shielded = _rates((0.90, 0.0), (0.91, 0.0), (0.92, 0.0), (0.94, 0.0), (0.99, 0.0))
    # c_T 1 would be best, but bare it collides 10 points more: out
    assert PLANNER_RULE.verdict(shielded, bare, 5.0) == 2.0
    # 2.9 points is not enough: keep 5
    shielded = _rates((0.90, 0.0), (0.91, 0.0), (0.92, 0.0), (0.929, 0.0), (0.5, 0.0))
    assert PLANNER_RULE.verdict(shielded, bare, 5.0) is None
    # a tie within a point goes to fewer collisions, then to the current c_T
    shielded = _rates((0.90, 0.0), (0.95, 0.01), (0.955, 0.0), (0.95, 0.0), (0.5, 0.0))
    assert PLANNER_RULE.verdict(shielded, bare, 5.0) == 3.0
    shielded = _rates((0.96, 0.0), (0.95, 0.0), (0.955, 0.0), (0.95, 0.0), (0.5, 0.0))
    assert PLANNER_RULE.verdict(shielded, bare, 5.0) is None


def test_planner_sets_are_new_seeds_on_the_map_suites() -> None:
    from daac.eval import validation as v

    older = [
        t.seed
        for name in dir(v)
        if name.endswith("_SETS") and name != "PLANNER_SETS"
        for t in getattr(v, name).values()
    ]
    assert older and not {t.seed for t in PLANNER_SETS.values()} & set(older)
    assert {t.scenario.removesuffix("-unmapped") for t in PLANNER_SETS.values()} == {
        "turtlebot3-world",
        "bookstore",
    }
    assert PLANNER_RULE.sets == tuple(PLANNER_SETS) and 5.0 in PLANNER_C_T_GRID


@pytest.mark.parametrize(
    "argv",
    [["--planner-ct", "ensemble", "seek"], ["--planner-ct", "--shield", "ensemble"],
     ["--planner-ct", "--fifth", "ensemble"]],
)  # fmt: skip
def test_default_rule_planner_ct_refuses_flags_that_do_not_go_together(argv: list[str]) -> None:
    res = subprocess.run(
        [sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2, res.stderr
    assert "error:" in res.stderr and "Traceback" not in res.stderr


def test_default_rule_counts_members_through_the_planner_and_shield() -> None:
    mod = load_script("default_rule")
    assert mod._members(mod._policy("ensemble", True, "astar")) == 3
    assert mod._members(mod._policy("ensemble", False, "astar")) == 3
    assert mod._members(mod._policy("ensemble", True, "astar", "goal")) == 0


def test_cli_planner_c_t_without_the_planner_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from test_inputs_cli import in_process, one_line_error

    res = in_process(capsys, "eval", "cluttered", "--policy", "daac", "--planner-c-t", "3")
    one_line_error(res, "--planner-c-t", "--planner astar")


@pytest.mark.parametrize("flag", ["--c-t", "--k-d", "--d-g", "--planner-c-t"])
def test_cli_daac_constants_with_another_policy_are_refused(
    capsys: pytest.CaptureFixture[str], flag: str
) -> None:
    """eqs. (15)-(16)'s constants change only DAAC: with another policy they would be
    silently ignored, so they are one error naming the flag."""
    from test_inputs_cli import in_process, one_line_error

    extra = ("--planner", "astar") if flag == "--planner-c-t" else ()
    res = in_process(capsys, "eval", "turtlebot3-world", "--policy", "goal", flag, "1", *extra)
    one_line_error(res, flag, "--policy daac")


def test_session_10s_recorded_figures_keep_the_threshold() -> None:
    """The pooled figures of session 10's run (docs/TRAINING.md, "Session 10"): no lower
    c_T qualifies (each raises bare collisions by more than 2 points), so the rule keeps 5;
    without the collision guard the best shielded gain (+2.5) is still under 3 points."""
    shielded = _rates((0.815, 0.0), (0.8325, 0.0), (0.84, 0.0), (0.788, 0.0), (0.84, 0.0))
    bare = _rates((0.688, 0.245), (0.648, 0.312), (0.558, 0.418), (0.50, 0.498), (0.507, 0.492))
    assert PLANNER_RULE.verdict(shielded, bare, 5.0) is None
    unguarded = {c: (s, 0.245) for c, (s, _) in bare.items()}
    assert PLANNER_RULE.verdict(shielded, unguarded, 5.0) is None
