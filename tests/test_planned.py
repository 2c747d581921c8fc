"""`--planner astar`: any policy behind the A* planner, on map worlds only."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _policies import Seeker
from daac.bench import Suite, run_bench
from daac.errors import DaacInputError
from daac.eval.factory import make_policy, policy_for_row
from daac.eval.metrics import summarize
from daac.eval.planned import PlannedPolicy, require_map
from daac.eval.runner import run_episodes
from daac.planning import PlannerConfig
from daac.sim.builtin import load_scenario

DAAC = [sys.executable, "-m", "daac.cli"]


def test_a_blind_seeker_tours_the_turtlebot3_pillars_only_with_the_planner() -> None:
    """The seeker ignores the scan: straight at the goals it hits a pillar; along the
    planned path (a short lookahead: nothing else keeps a blind robot off the walls)
    it reaches all four goals of the tour."""
    (alone,) = run_episodes("turtlebot3-tour", Seeker(), episodes=1, noise_std=0)
    blind = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0))
    (planned,) = run_episodes("turtlebot3-tour", blind, episodes=1, noise_std=0)
    assert alone.outcome == "collision" and alone.goals_reached < 4
    assert planned.outcome == "success" and planned.goals_reached == 4
    assert planned.min_clearance > 0.0


def test_daac_reaches_goals_on_the_turtlebot3_map_with_the_planner() -> None:
    policy = make_policy("daac", setup="seek", planner="astar")  # one Avoidance network
    assert policy.name == "daac+planner"
    res = run_episodes("turtlebot3-world", policy, episodes=8, seed=31, batch=8, noise_std=0)
    s = summarize(res)
    # DAAC+planner reaches ~70% of validation goals here (docs/RESULTS.md); a planner that
    # fed wrong waypoints would leave it far below half
    assert s["success_rate"] >= 0.5, [r.outcome for r in res]
    assert all(r.goals_reached == 1 for r in res if r.outcome == "success")


def test_the_waypoint_is_recorded_and_lies_on_free_space() -> None:
    policy = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0))
    (r,) = run_episodes("turtlebot3-tour", policy, episodes=1, noise_std=0, record=True)
    assert r.trace is not None
    wp = r.trace.policy_data["waypoint"]
    assert wp.shape == (r.steps, 2) and np.isfinite(wp).all()
    world = load_scenario("turtlebot3-tour").episode(0, np.random.default_rng(0)).world
    assert (world.clearance(wp) > 0.177).all()


def test_a_scenario_without_a_map_is_one_clear_error() -> None:
    with pytest.raises(DaacInputError, match=r"three-goals.*no map"):
        require_map(load_scenario("three-goals"))
    with pytest.raises(DaacInputError, match="no map"):
        run_episodes("three-goals", PlannedPolicy(Seeker()), episodes=1)
    res = subprocess.run(
        [*DAAC, "eval", "three-goals", "--policy", "daac", "--planner", "astar"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "three-goals" in res.stderr and "map" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_bench_planner_rows_run_on_map_suites_only(tmp_path: Path) -> None:
    room = tmp_path / "room.yaml"
    room.write_text(
        "name: room\nworld:\n  bounds: [-1, -1, 5, 1]\n"
        "episodes:\n  - start: [0, 0, 0]\n    goals: [[3, 0]]\n"
        "max_steps_per_goal: 60\n"
    )
    suites = [
        Suite("room", str(room), episodes=2, seed=0),
        Suite("tour", "turtlebot3-tour", episodes=2, seed=0),
    ]
    policies = {
        "seek": Seeker(),
        "seek+planner": PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0)),
    }
    table = run_bench(policies, tmp_path / "b", suites=suites, progress=False)
    assert set(table["seek"]) == {"room", "tour"}
    assert set(table["seek+planner"]) == {"tour"}
    assert table["seek+planner"]["tour"]["success_rate"] > table["seek"]["tour"]["success_rate"]
    rows = list(csv.DictReader((tmp_path / "b" / "results.csv").open()))
    assert [(r["policy"], r["suite"]) for r in rows] == [
        ("seek", "room"),
        ("seek", "tour"),
        ("seek+planner", "tour"),
    ]
    md = (tmp_path / "b" / "results.md").read_text()
    assert "| seek+planner | - | - | - |" in md


def test_bench_rows_name_the_planner() -> None:
    assert policy_for_row("daac+planner").name == "daac+planner"
    assert policy_for_row("qd-paper+planner").name == "qd-paper+planner"
    with pytest.raises(DaacInputError, match="planner"):
        policy_for_row("daac+planer")


def test_planner_rows_drive_the_inner_policys_action_set_and_shield_it() -> None:
    from daac.sim.action_sets import action_table

    spin = [tuple(a) for a in action_table("spin-stop")]
    planned = policy_for_row("daac-spin+planner")
    # before: the planner hid the action table, so a spin-stop policy drove a Table 1
    # robot and the shield in front of it checked Table 1's actions
    assert [tuple(a) for a in planned.actions] == spin
    shielded = policy_for_row("daac-spin+planner+shield")
    assert [tuple(a) for a in shielded.shield.actions] == spin
    assert (
        shielded.needs_map
        and make_policy("daac", setup="seek", planner="astar", shield=True).needs_map
    )
    for row in ("daac+planner+shield", "daac-robust+planner+shield", "daac-spin+planner+shield"):
        assert policy_for_row(row).name == row


class Recorder(Seeker):
    """The seeker, keeping every goal observation it was handed."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[np.ndarray] = []

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.seen.append(np.array(obs["goal"], copy=True))
        return super().act(obs)


@pytest.mark.parametrize("told", ["path", "carrot"])
def test_the_controller_is_told_the_path_or_the_carrot_distance(told: str) -> None:
    inner = Recorder()
    cfg = PlannerConfig(lookahead=1.0, waypoint_distance=told)
    policy = PlannedPolicy(inner, cfg)
    (r,) = run_episodes("turtlebot3-tour", policy, episodes=1, noise_std=0, record=True)
    assert r.trace is not None
    wp, pose = r.trace.policy_data["waypoint"], r.trace.pose[:-1]
    d = np.array([g[0, 0] for g in inner.seen])
    to_carrot = np.hypot(*(wp - pose[:, :2]).T)
    if told == "path":
        assert (d <= cfg.lookahead + 1e-6).all() and (d > to_carrot + 0.05).any()
    else:
        assert (d <= to_carrot + 1e-5).all()  # never farther than the carrot itself
    assert r.trace.policy_data["replan"].sum() >= 4  # one plan per goal at least
