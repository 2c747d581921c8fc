"""Crash classification from recorded traces (daac.eval.crashes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import _policies
from daac.eval.crashes import breakdown, classify, lambda_split, lambda_text, turning_width
from daac.eval.runner import run_episodes
from daac.safety.policy import ShieldedPolicy
from daac.sim import constants as C
from daac.sim.config import LidarConfig, RobotConfig


class Straight(_policies.Straight):
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.last = {"lam": np.full(len(obs["scan"]), 2.0)}  # as if avoidance steered
        return super().act(obs)


class NearestLam(_policies.Straight):
    """Straight ahead, reporting the nearest return as its lambda (large far from walls)."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.last = {"lam": obs["scan"].min(axis=1).astype(np.float64)}
        return super().act(obs)


class WithDg(Straight):
    def __init__(self) -> None:
        super().__init__()
        self.params = {"d_close": 10.0}  # as DAAC records D_g: every goal here is within it


def room(tmp: Path, name: str, bounds: str, obstacles: str, goal: str) -> Path:
    p = tmp / f"{name}.yaml"
    p.write_text(
        f"name: {name}\nworld:\n  bounds: {bounds}\n  obstacles:\n{obstacles}"
        f"episodes:\n  - start: [0.6, 0.0, 0.0]\n    goals: [{goal}]\n"
        "max_steps_per_goal: 200\nlidar: {noise_std: 0.0}\n"
    )
    return p


def test_turning_width_of_table1() -> None:
    assert abs(turning_width(C.ACTIONS, C.ROBOT_RADIUS) - 2 * (0.1 / 0.3 + 0.177)) < 1e-9


def test_head_on_wall_and_narrow_corridor(tmp_path: Path) -> None:
    wall = "    - wall: {from: [2.5, -2.5], to: [2.5, 2.5], thickness: 0.1}\n"
    open_room = room(tmp_path, "open", "[0.0, -2.5, 6.0, 2.5]", wall, "[5.0, 2.0]")
    (r,) = run_episodes(open_room, Straight(), episodes=1, record=True)
    c = classify(r)
    assert c is not None and c.geometry == "head-on wall" and c.controller == "avoid"
    assert 0 < c.ttc_s < 2.0  # 0.5 m - 0.177 m at 0.4 m/s: under a second
    # the same wall at the end of a corridor 0.9 m wide: no room to turn round
    corridor = wall + (
        "    - wall: {from: [0.0, 0.45], to: [2.5, 0.45], thickness: 0.05}\n"
        "    - wall: {from: [0.0, -0.45], to: [2.5, -0.45], thickness: 0.05}\n"
    )
    narrow = room(tmp_path, "narrow", "[0.0, -2.5, 6.0, 2.5]", corridor, "[5.0, 2.0]")
    (r2,) = run_episodes(narrow, Straight(), episodes=1, record=True)
    c2 = classify(r2)
    assert c2 is not None and c2.geometry == "gap < turning circle"
    # the goal just in front of the wall
    near_goal = room(tmp_path, "goalwall", "[0.0, -2.5, 6.0, 2.5]", wall, "[2.2, 0.9]")
    (r3,) = run_episodes(near_goal, Straight(), episodes=1, record=True)
    c3 = classify(r3)
    assert c3 is not None and c3.geometry == "goal near a wall"
    counts = breakdown([c, c2, c3])
    assert counts["geometry"]["head-on wall"] == 1 and counts["controller"]["avoid"] == 3
    # the open room: a clear first scan, the goal (5, 2) far beyond the wall at x = 2.45
    assert not c.from_start and c.lam_median == 2.0 and not c.near_goal
    x, y = r.trace.pose[-1, :2] if r.trace is not None else (np.nan, np.nan)
    assert abs(c.goal_m - np.hypot(5.0 - x, 2.0 - y)) < 0.05 and c.goal_m > 2.0


def test_danger_from_the_start_and_within_d_g(tmp_path: Path) -> None:
    # the wall's face 0.35 m ahead of the start: danger (< 0.5 m) on the very first scan
    wall = "    - wall: {from: [1.0, -2.5], to: [1.0, 2.5], thickness: 0.1}\n"
    close = room(tmp_path, "close", "[0.0, -2.5, 6.0, 2.5]", wall, "[5.0, 2.0]")
    (r,) = run_episodes(close, Straight(), episodes=1, record=True)
    c = classify(r)
    assert c is not None and c.from_start and not c.near_goal
    (r2,) = run_episodes(close, WithDg(), episodes=1, record=True)
    c2 = classify(r2)
    assert c2 is not None and c2.near_goal and c2.goal_m < 10.0


def test_lambda_at_the_shield_overrides(tmp_path: Path) -> None:
    wall = "    - wall: {from: [3.0, -2.5], to: [3.0, 2.5], thickness: 0.1}\n"
    path = room(tmp_path, "toward", "[0.0, -2.5, 6.0, 2.5]", wall, "[5.0, 0.0]")
    shielded = ShieldedPolicy(NearestLam(), RobotConfig(), LidarConfig())
    results = run_episodes(path, shielded, episodes=1, record=True)
    traces = [r.trace for r in results if r.trace is not None]
    at, rest = lambda_split(traces)
    steps = sum(len(t.action) for t in traces)
    overridden = sum(int(np.sum(t.policy_data["override"])) for t in traces)
    assert len(at) == overridden > 0 and len(at) + len(rest) == steps
    # the shield steps in only near the wall, where this policy's lambda (the nearest
    # return) is under 1 m; the decisions it left alone include the clear start
    assert at.max() < 1.0 < rest.max()
    assert lambda_split([]) == (pytest.approx(np.zeros(0)), pytest.approx(np.zeros(0)))


def test_lambda_text() -> None:
    text = lambda_text(np.array([0.0, 0.5, 2.0, 3.0]))
    assert text == "median 1.25 (goal / mixed / avoid: 1 / 1 / 2)"
    assert lambda_text(np.zeros(0)) == "-"


def test_successes_are_not_crashes(tmp_path: Path) -> None:
    empty = room(tmp_path, "empty", "[0.0, -2.5, 6.0, 2.5]", "    []\n", "[3.0, 0.0]")
    (r,) = run_episodes(empty, Straight(), episodes=1, record=True)
    assert r.outcome == "success" and classify(r) is None
