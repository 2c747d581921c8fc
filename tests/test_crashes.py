"""Crash classification from recorded traces (daac.eval.crashes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import _policies
from daac.eval.crashes import breakdown, classify, turning_width
from daac.eval.runner import run_episodes
from daac.sim import constants as C


class Straight(_policies.Straight):
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.last = {"lam": np.full(len(obs["scan"]), 2.0)}  # as if avoidance steered
        return super().act(obs)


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


def test_successes_are_not_crashes(tmp_path: Path) -> None:
    empty = room(tmp_path, "empty", "[0.0, -2.5, 6.0, 2.5]", "    []\n", "[3.0, 0.0]")
    (r,) = run_episodes(empty, Straight(), episodes=1, record=True)
    assert r.outcome == "success" and classify(r) is None
