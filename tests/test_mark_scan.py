"""The planner's obstacle layer (``PlannerConfig.mark_scan``): lidar returns marked in each
robot's own costmap for the episode, and the plans that go round what it saw."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from _policies import Seeker
from daac.errors import DaacInputError
from daac.eval.planned import PlannedPolicy
from daac.eval.runner import run_episodes
from daac.planning import Costmap, PlannerConfig
from daac.planning.marking import ScanMarks
from daac.sim.builtin import load_scenario
from daac.sim.scenario_file import load_scenario_file

REPO = Path(__file__).resolve().parent.parent
TB3_MAP = REPO / "src" / "daac" / "data" / "maps" / "turtlebot3_world" / "map.yaml"
# An unmapped wall across the corridor between the pillar rows y = 0 and y = -1.1:
# the straight way from (-2, -0.55) to (2, -0.55) is closed, the ways round are open.
WALL = {"wall": {"from": [0.0, -0.3], "to": [0.0, -0.8], "thickness": 0.1}}
START, GOAL = [-2.0, -0.55, math.pi], [2.0, -0.55]  # facing away: the wall is behind the fov


def blocked(tmp_path: Path, unmapped: list[dict[str, Any]] | None = None) -> Path:
    doc: dict[str, Any] = {
        "name": "wall",
        "world": {"map": str(TB3_MAP), "unmapped": [WALL] if unmapped is None else unmapped},
        "episodes": [{"start": START, "goals": [GOAL]}],
        "max_steps_per_goal": 400,
    }
    path = tmp_path / "wall.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def true_scan(sc: Any, ep: Any, pose: list[float]) -> np.ndarray:
    sim = sc.make_sim(1)
    sim.set_world(0, ep.world)
    sim.pose[0] = pose
    sim.observe(np.array([0]), np.random.default_rng(0))
    return np.asarray(sim.true_scan[0], dtype=np.float64)


def test_marks_come_only_from_the_scan(tmp_path: Path) -> None:
    """An unmapped disc 1.85 m ahead is marked from a 4 m lidar's scan and not from a 1.5 m
    one's (out of range); every newly lethal cell lies within the lethal distance of a
    return's cell, and every cell that close to a return is lethal; the map's own costmap
    is not written, and a scan with no return marks nothing."""
    disc = {"circle": {"center": [0.0, -0.55], "radius": 0.15}}
    sc = load_scenario_file(blocked(tmp_path, [disc]))
    ep = sc.episodes[0]
    base = Costmap(ep.planner_world, PlannerConfig())
    before = base.cost.copy()
    at = np.array([[0.0, -0.55]])
    assert not bool(base.lethal_at(at)[0])
    pose = [-2.0, -0.55, 0.0]
    r = PlannerConfig().lethal_distance
    for range_max, seen in ((4.0, True), (1.5, False)):
        short = dataclasses.replace(sc, lidar=dataclasses.replace(sc.lidar, range_max=range_max))
        scan = true_scan(short, ep, pose)
        marks = ScanMarks(base, short.lidar)
        newly = marks.mark(np.array(pose), scan)
        assert (newly > 0) is seen  # returns on the map's own obstacles mark nothing new
        cm = marks.costmap
        assert bool(cm.lethal_at(at)[0]) is seen
        pts = marks.points(np.array(pose), scan)
        assert len(pts) and float(np.hypot(*(pts - pose[:2]).T).max()) < range_max
        cells = np.column_stack([
            np.floor((pts[:, 1] - cm.origin[1]) / cm.resolution),
            np.floor((pts[:, 0] - cm.origin[0]) / cm.resolution),
        ])  # fmt: skip
        centres = cm.centres(cells)
        new = np.argwhere(np.isinf(cm.cost) & np.isfinite(before))
        if len(new):
            gap = cm.centres(new)[:, None, :] - centres[None]
            assert float(np.hypot(gap[..., 0], gap[..., 1]).min(axis=1).max()) <= r + 1e-9
        ii, jj = np.meshgrid(np.arange(cm.shape[0]), np.arange(cm.shape[1]), indexing="ij")
        allc = cm.centres(np.column_stack([ii.ravel(), jj.ravel()]))
        for c in centres[:: max(1, len(centres) // 12)]:
            close = np.hypot(*(allc - c).T) <= r - 1e-9
            assert np.isinf(cm.cost.ravel()[close]).all()
    np.testing.assert_array_equal(base.cost, before)  # the map's costmap is untouched
    quiet = ScanMarks(base, sc.lidar)
    assert quiet.mark(np.array(pose), np.full(sc.lidar.beams, sc.lidar.range_max)) == 0
    np.testing.assert_array_equal(quiet.costmap.cost, before)


def test_a_blind_policy_gets_a_path_round_an_unmapped_wall_once_it_sees_it(
    tmp_path: Path,
) -> None:
    """Facing away, the robot cannot see the wall at first: its first plan runs through it.
    Once it turns towards the goal the wall is marked and the planner replans round it; with
    mark_scan off the path stays through the wall and the blind seeker drives into it."""
    path = blocked(tmp_path)
    runs = {}
    for on in (False, True):
        policy = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0, mark_scan=on))
        (res,) = run_episodes(path, policy, episodes=1, noise_std=0, record=True)
        assert res.trace is not None
        runs[on] = (res, res.trace.policy_data["replan"], res.trace.policy_data["waypoint"])
    (off, off_replan, off_wp), (on, on_replan, on_wp) = runs[False], runs[True]
    np.testing.assert_array_equal(on_wp[0], off_wp[0])  # the first plan: through the wall
    assert abs(on_wp[0, 1] + 0.55) < 0.1 and on_wp[0, 0] > START[0] + 0.5
    assert off.outcome == "collision" and on.outcome == "success"
    assert float(np.abs(off_wp[:, 1] + 0.55).max()) < 0.15  # off: the path stays through it
    x, y = off.trace.pose[-1, :2]  # type: ignore[union-attr]
    assert abs(x) < 0.05 + 0.177 + 0.05 and -0.85 < y < -0.25  # it hit the wall
    seen = int(np.flatnonzero(on_replan)[1])  # the replan once the wall is in view
    strays = np.flatnonzero(off_replan)[1:]  # off: replans only as it strays (turning round)
    assert 0 < seen < int(strays[0])  # on: the wall in view, not a stray, made it replan
    assert float(np.abs(on_wp[seen:, 1] + 0.55).max()) > 0.5  # a path round the wall
    assert not on_replan[seen + 1 : seen + 5].any()  # and not a new plan every step


def test_marks_are_per_robot_and_per_episode(tmp_path: Path) -> None:
    """Two robots on the same map at batch 2: a return seen by robot 0 is marked only in
    robot 0's costmap; a new episode of robot 0 starts from the map alone again."""
    disc = {"circle": {"center": [-1.0, -0.55], "radius": 0.15}}
    sc = load_scenario_file(blocked(tmp_path, [disc]))
    ep = sc.episodes[0]
    policy = PlannedPolicy(Seeker(), PlannerConfig(mark_scan=True), sc.lidar)
    policy.reset(2)
    policy.begin_episodes(np.array([0, 1]), [ep, ep])
    pose = np.array([[-2.0, -0.55, 0.0], [-2.0, -0.55, 0.0]])
    scan = np.stack(
        [true_scan(sc, ep, list(pose[0])), np.full(sc.lidar.beams, sc.lidar.range_max)]
    ).astype(np.float32)
    goal = np.array([[4.0, 0.0], [4.0, 0.0]], dtype=np.float32)
    policy.act({"scan": scan, "goal": goal, "pose": pose, "slot": np.arange(2)})
    at = np.array([[-1.0, -0.55]])
    world = policy._world[0]
    assert world is not None
    assert bool(policy._robot_costmap(0, world).lethal_at(at)[0])
    assert not bool(policy._robot_costmap(1, world).lethal_at(at)[0])
    assert not bool(policy._costmap(world).lethal_at(at)[0])  # the shared map's costmap
    policy.begin_episodes(np.array([0]), [ep])  # robot 0's next episode
    assert not bool(policy._robot_costmap(0, world).lethal_at(at)[0])
    policy.act({"scan": scan, "goal": goal, "pose": pose, "slot": np.arange(2)})
    policy.episode_start(np.array([True, False]))
    assert not bool(policy._robot_costmap(0, world).lethal_at(at)[0])


# Measured on main before mark_scan existed (PlannedPolicy(Seeker(), lookahead 1), seed 123):
# outcome, steps and path length (float.hex) of episodes 0-3 at batch 4.
PINNED = {
    "turtlebot3-world-unmapped": [
        ("success", 64, "0x1.d1e0b501016fcp+0"),
        ("success", 60, "0x1.23d2e952ad237p+1"),
        ("collision", 55, "0x1.198ec97be2b76p+0"),
        ("collision", 56, "0x1.2e09aac390cbbp+0"),
    ],
    "bookstore-unmapped": [
        ("collision", 49, "0x1.2e11ec9917cd0p+1"),
        ("success", 144, "0x1.0adffa3f723bfp+3"),
        ("collision", 75, "0x1.b5be55473c3bdp+1"),
        ("collision", 18, "0x1.7095af530cddcp-2"),
    ],
}
# sha256 (first 16 hex) of the recorded poses of episodes 0-1 behind the default planner.
PINNED_POSES = {
    "turtlebot3-world": ["6f70dfd7f05a758f", "cb0c27412071ea0a"],
    "bookstore": ["351be4e1c11cb56a", "e1ef97129614f957"],
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_mark_scan_off_runs_bit_for_bit_as_before(name: str) -> None:
    policy = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0, mark_scan=False))
    res = run_episodes(name, policy, episodes=4, seed=123, batch=4)
    assert [(r.outcome, r.steps, r.path_length.hex()) for r in res] == PINNED[name]


@pytest.mark.parametrize("name", sorted(PINNED_POSES))
def test_default_planner_trajectories_are_pinned(name: str) -> None:
    res = run_episodes(name, PlannedPolicy(Seeker()), episodes=2, seed=123, batch=2, record=True)
    got = [hashlib.sha256(r.trace.pose.tobytes()).hexdigest()[:16] for r in res]  # type: ignore[union-attr]
    assert got == PINNED_POSES[name]


def test_mark_scan_is_checked_and_reaches_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(DaacInputError, match=r"planner\.mark_scan"):
        PlannerConfig(mark_scan=1)  # type: ignore[arg-type]
    from daac.cli.parser import build_parser

    args = build_parser().parse_args(
        ["eval", "turtlebot3-world", "--policy", "goal", "--planner", "astar",
         "--planner-mark-scan"]
    )  # fmt: skip
    assert args.planner_mark_scan is True
    from daac.cli import main

    assert main(["eval", "turtlebot3-world", "--policy", "goal", "--planner-mark-scan"]) != 0
    assert "--planner-mark-scan" in capsys.readouterr().err
    from daac.eval.factory import make_policy

    sc = load_scenario("turtlebot3-world")
    pol = make_policy(
        "goal", planner="astar", planner_config=PlannerConfig(mark_scan=True), lidar=sc.lidar,
        shield=True,
    )  # fmt: skip
    inner: Any = pol
    while not isinstance(inner, PlannedPolicy):
        inner = inner.inner
    assert inner.config.mark_scan and inner.lidar == sc.lidar


@pytest.mark.parametrize("mark_scan", [False, True])
def test_a_slot_whose_episode_has_ended_neither_replans_nor_marks(mark_scan: bool) -> None:
    """Two episodes side by side (batch 2): the slot that arrives first is parked while the
    other drives on, and the runner keeps stepping it on its last observation. Its replans
    stop with its episode (the policy's count is the trace's, step for step), and with
    mark_scan its costmap takes no scan after the last step of its episode."""
    sc = load_scenario("turtlebot3-world-unmapped")
    policy = PlannedPolicy(Seeker(), PlannerConfig(mark_scan=mark_scan), sc.lidar)
    res = run_episodes(sc, policy, episodes=2, seed=123, batch=2, record=True)
    assert [r.outcome for r in res] == ["success", "success"]
    assert res[0].steps != res[1].steps  # one of the two slots waits for the other
    for r in res:  # episode k ran in slot k
        assert r.trace is not None
        assert int(policy.replans[r.index]) == int(r.trace.policy_data["replan"].sum()) >= 1
        marks = policy._marks[r.index]
        assert (marks is not None) is mark_scan
        if marks is not None:
            assert marks.stamp == r.steps  # one scan marked per step of its episode


def test_running_must_be_one_boolean_a_row() -> None:
    sc = load_scenario("turtlebot3-world-unmapped")
    ep = sc.episode(0, np.random.default_rng(0))
    policy = PlannedPolicy(Seeker(), PlannerConfig(mark_scan=True), sc.lidar)
    policy.reset(2)
    policy.begin_episodes(np.array([0, 1]), [ep, ep])
    obs = {
        "scan": np.full((2, sc.lidar.beams), sc.lidar.range_max, dtype=np.float32),
        "goal": np.array([[2.0, 0.0], [2.0, 0.0]], dtype=np.float32),
        "pose": np.array([ep.start, ep.start], dtype=np.float64),
    }
    policy.act({**obs, "running": np.array([True, False])})
    assert policy.replans.tolist() == [1, 0] and policy.last["replan"].tolist() == [True, False]
    assert np.isnan(policy.last["waypoint"][1]).all()
    with pytest.raises(ValueError, match=r"obs\['running'\] as 2 booleans"):
        policy.act({**obs, "running": np.array([1, 0])})
