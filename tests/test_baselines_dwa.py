"""The DWA baseline: Policy protocol, geometry against brute force, decisions, closed loop."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from daac.baselines import DWAConfig, DWAPolicy
from daac.baselines.dwa import arc_trajectories, free_arc_length, nearest_obstacle
from daac.envs import NAV_ENV_ID
from daac.eval.policy import Policy
from daac.sim.action_sets import ACTION_SETS
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import integrate_arc

ROBOT = RobotConfig()
LIDAR = LidarConfig()

BOX_ROOM = """\
name: box-room
world:
  bounds: [0.0, 0.0, 6.0, 4.0]
  obstacles:
    - box: {center: [3.0, 2.05], size: [0.6, 0.8], yaw: 0.0}
episodes:
  - start: [1.0, 2.0, 0.0]
    goals: [[5.0, 2.0]]
max_steps_per_goal: 300
"""


def empty_scan(n: int = 1) -> np.ndarray:
    """Nothing in range: every beam reads range_max."""
    return np.full((n, LIDAR.beams), LIDAR.range_max, dtype=np.float32)


def wall_scan(distance: float) -> np.ndarray:
    """Ranges (1, beams) of an endless wall ``distance`` metres ahead, square to the heading."""
    c = np.cos(LIDAR.angles)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, distance / np.maximum(c, 1e-9), np.inf)
    return np.minimum(r, LIDAR.range_max).astype(np.float32)[None]


def obs(scan: np.ndarray, d: float, phi: float) -> dict[str, np.ndarray]:
    return {"scan": scan, "goal": np.array([[d, phi]], dtype=np.float32)}


def test_is_a_policy() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    assert isinstance(pol, Policy)
    assert pol.name == "dwa"
    pol.reset(3)
    a = pol.act({"scan": empty_scan(3), "goal": np.tile([[2.0, 0.0]], (3, 1)).astype(np.float32)})
    assert a.shape == (3,) and a.dtype == np.int64
    assert all(v.shape[0] == 3 for v in pol.last.values())
    assert pol.last["score"].shape == (3, len(ROBOT.actions))


def test_empty_scan_heads_to_goal() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    w = ROBOT.action_array[:, 1]
    pol.reset(1)
    assert pol.act(obs(empty_scan(), 3.0, 0.0))[0] == 0  # straight ahead: a1
    pol.reset(1)
    assert w[pol.act(obs(empty_scan(), 3.0, 1.2))[0]] > 0  # goal on the left: turn left
    pol.reset(1)
    assert w[pol.act(obs(empty_scan(), 3.0, -1.2))[0]] < 0  # goal on the right: turn right
    assert pol.last["admissible"].all() and not pol.last["fallback"].any()


def test_wall_ahead_is_not_driven_into() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    pol.reset(1)
    a = pol.act(obs(wall_scan(0.6), 3.0, 0.0))
    assert a[0] != 0
    assert not pol.last["admissible"][0, 0]  # straight collides within the horizon
    assert pol.last["time_to_collision"][0, 0] < pol.config.horizon


def test_no_admissible_action_takes_the_longest_clear() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    a = pol.act(obs(wall_scan(0.3), 3.0, 0.0))  # 0.12 m of room: every arc hits the wall
    assert pol.last["fallback"][0] and not pol.last["admissible"].any()
    ttc = pol.last["time_to_collision"][0]
    assert ttc[a[0]] == ttc.max() > ttc[0]  # a turn outlasts going straight


def test_choice_is_admissible_and_escapable_when_it_can_be() -> None:
    rng = np.random.default_rng(3)
    n = 256
    scans = np.full((n, LIDAR.beams), LIDAR.range_max)
    for i in range(n):  # a few patches of obstacle at random bearings and ranges
        for _ in range(rng.integers(1, 4)):
            b0, width = rng.integers(0, LIDAR.beams), rng.integers(5, 30)
            scans[i, b0 : b0 + width] = rng.uniform(0.3, 1.0)
    scans = scans.astype(np.float32)
    goals = np.c_[rng.uniform(0.5, 5.0, n), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)
    pol = DWAPolicy(ROBOT, LIDAR)
    a = pol.act({"scan": scans, "goal": goals})
    adm, esc = pol.last["admissible"], pol.last["escapable"]
    rows = np.arange(n)
    can = (adm & esc).any(axis=1)
    assert (adm & ~esc).any(axis=1)[can].sum() >= 5  # the check has something to reject
    assert (adm[rows, a] & esc[rows, a])[can].all()
    some = adm.any(axis=1)
    assert adm[rows, a][some].all()
    np.testing.assert_array_equal(pol.last["fallback"], ~some)


def test_same_input_same_output() -> None:
    rng = np.random.default_rng(7)
    n = 16
    scans = rng.uniform(0.3, LIDAR.range_max, (n, LIDAR.beams)).astype(np.float32)
    scans[:, ::4] = LIDAR.range_max
    goals = np.c_[rng.uniform(0.5, 5.0, n), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)
    o = {"scan": scans, "goal": goals}
    p1, p2 = DWAPolicy(ROBOT, LIDAR), DWAPolicy(ROBOT, LIDAR)
    a1, a2 = p1.act(o), p2.act(o)
    np.testing.assert_array_equal(a1, a2)
    for key in p1.last:
        np.testing.assert_array_equal(p1.last[key], p2.last[key])
    p1.reset(n)
    np.testing.assert_array_equal(p1.act(o), a1)  # reset forgets the turn memory
    # the batch decides each robot as it would alone
    single = []
    for i in range(n):
        p2.reset(1)
        single.append(p2.act({"scan": scans[i : i + 1], "goal": goals[i : i + 1]})[0])
    np.testing.assert_array_equal(a1, single)


def test_trajectories_are_the_sims_arcs() -> None:
    traj = arc_trajectories(ROBOT.action_array, 1.0, 0.2)
    assert traj.shape == (len(ROBOT.actions), 5, 3)
    for k, (v, w) in enumerate(ROBOT.action_array):
        pose = (0.0, 0.0, 0.0)
        for s in range(5):  # five held steps of dt = 0.2 s, as the env integrates them
            pose = integrate_arc(*pose, v, w, 0.2)
            np.testing.assert_allclose(traj[k, s], pose, atol=1e-12)


def test_nearest_obstacle_against_brute_force() -> None:
    rng = np.random.default_rng(1)
    scan = rng.uniform(0.1, LIDAR.range_max, (4, LIDAR.beams))
    scan[rng.random(scan.shape) < 0.3] = LIDAR.range_max  # no return
    scan[0, 5] = np.inf
    scan[3] = LIDAR.range_max  # a robot that sees nothing
    pts = rng.uniform(-2.0, 2.0, (50, 2))
    ang = LIDAR.angles
    got = nearest_obstacle(scan, np.cos(ang), np.sin(ang), LIDAR.range_max, pts[:, 0], pts[:, 1])
    for i in range(4):
        keep = np.isfinite(scan[i]) & (scan[i] < LIDAR.range_max)
        ob = np.c_[scan[i, keep] * np.cos(ang[keep]), scan[i, keep] * np.sin(ang[keep])]
        want = (
            np.hypot(*(pts[:, None, :] - ob[None]).transpose(2, 0, 1)).min(axis=1)
            if keep.any()
            else np.full(len(pts), np.inf)
        )
        np.testing.assert_allclose(got[i], want, rtol=1e-12)


def test_free_arc_length_against_marching() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1.5, 1.5, (1, 40, 2))
    r, cap = ROBOT.radius, 4.0
    got = free_arc_length(pts, ROBOT.action_array, r, cap)
    ds = 1e-3
    for k, (v, w) in enumerate(ROBOT.action_array):
        s = np.arange(0.0, cap, ds)
        t = s / v
        if w == 0:
            path = np.c_[s, np.zeros_like(s)]
        else:
            path = np.c_[v / w * np.sin(w * t), v / w * (1 - np.cos(w * t))]
        touch = np.hypot(*(path[:, None, :] - pts[0][None]).transpose(2, 0, 1)).min(axis=1) < r
        want = s[touch.argmax()] if touch.any() else cap
        assert got[0, k] == pytest.approx(want, abs=5 * ds)


def test_braking_check_is_the_dwa_rule() -> None:
    short = DWAConfig(horizon=0.2, escape_check=False)
    o = obs(wall_scan(0.45), 3.0, 0.0)  # free arc straight ahead: 0.45 - 0.177 = 0.273 m
    pol = DWAPolicy(ROBOT, LIDAR, short)
    pol.act(o)
    assert pol.last["admissible"][0, 0]  # 0.2 s of 0.4 m/s leaves 0.19 m of clearance
    soft = DWAPolicy(ROBOT, LIDAR, dataclasses.replace(short, braking_check=True, brake_decel=0.2))
    soft.act(o)
    assert not soft.last["admissible"][0, 0]  # 0.4 > sqrt(2 * 0.273 * 0.2) = 0.33 m/s
    hard = DWAPolicy(ROBOT, LIDAR, dataclasses.replace(short, braking_check=True, brake_decel=0.5))
    hard.act(o)
    assert hard.last["admissible"][0, 0]  # 0.4 <= sqrt(2 * 0.273 * 0.5) = 0.52 m/s


def test_oscillation_rule_keeps_the_turn() -> None:
    w = ROBOT.action_array[:, 1]
    blocked = obs(wall_scan(1.0), 3.0, -0.05)  # straight blocked, goal a hair to the right
    free = DWAPolicy(ROBOT, LIDAR, DWAConfig(oscillation_reset_angle=0.0))
    assert w[free.act(blocked)[0]] < 0
    pol = DWAPolicy(ROBOT, LIDAR)
    assert w[pol.act(obs(empty_scan(), 3.0, 1.0))[0]] > 0  # starts a left turn
    assert w[pol.act(blocked)[0]] > 0  # and does not flip back right at once


def test_bad_shapes_are_refused() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    with pytest.raises(ValueError, match="scan"):
        pol.act({"scan": np.zeros((1, 10)), "goal": np.zeros((1, 2))})
    with pytest.raises(ValueError, match="goal"):
        pol.act({"scan": empty_scan(2), "goal": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="horizon"):
        DWAConfig(horizon=0.0)


def drive(env: gym.Env, choose: Callable[[dict], int]) -> tuple[dict, np.ndarray]:
    """Run one episode; the last info and the poses (T, 3) visited."""
    obs_, info = env.reset(seed=0)
    poses = [info["pose"]]
    while True:
        obs_, _, term, trunc, info = env.step(choose(obs_))
        poses.append(info["pose"])
        if term or trunc:
            return info, np.array(poses)


def test_closed_loop_around_a_box(tmp_path: Path) -> None:
    path = tmp_path / "box_room.yaml"
    path.write_text(BOX_ROOM)
    env = gym.make(NAV_ENV_ID, scenario=str(path))
    # the box really is in the way: driving straight crashes into it
    assert drive(env, lambda o: 0)[0]["outcome"] == "collision"
    sc = env.unwrapped.scenario
    pol = DWAPolicy(sc.robot, sc.lidar)
    pol.reset(1)
    info, poses = drive(
        env, lambda o: int(pol.act({"scan": o["scan"][None], "goal": o["goal"][None]})[0])
    )
    assert info["outcome"] == "success", info
    assert info["goals_reached"] == 1
    assert info["steps"] <= sc.max_steps_per_goal
    beside = np.abs(poses[:, 0] - 3.0) < 0.3  # passing the box (x in [2.7, 3.3])
    assert beside.any() and np.all(np.abs(poses[beside, 1] - 2.05) > 0.4 + sc.robot.radius)
    env.close()


def test_episode_start_forgets_only_the_masked_slots() -> None:
    pol = DWAPolicy(ROBOT, LIDAR)
    pol.reset(3)
    goal = np.array([[2.0, 1.5], [2.0, -1.5], [2.0, 1.5]], dtype=np.float32)
    pol.act({"scan": empty_scan(3), "goal": goal})  # everyone turns: memory is set
    assert np.all(pol._sign != 0)
    pol.episode_start(np.array([False, True, False]))
    assert pol._sign[1] == 0 and pol._sign[0] != 0 and pol._sign[2] != 0
    assert np.isinf(pol._turned[1]) and np.isfinite(pol._turned[0])
    with pytest.raises(ValueError, match="mask"):
        pol.episode_start(np.ones(2, dtype=bool))


def test_results_do_not_depend_on_the_batch_size() -> None:
    """With noise off, episode k is the same at any --batch (issue 9 item 6).

    Before the per-robot reset, a refilled slot inherited the previous
    episode's oscillation memory and a shrinking batch wiped everyone's.
    """
    from daac.eval.runner import run_episodes

    def run(batch: int) -> list[tuple]:
        res = run_episodes(
            "cluttered", DWAPolicy(ROBOT, LIDAR), episodes=10, seed=7, batch=batch, noise_std=0.0
        )
        return [(r.index, r.outcome, r.steps, round(r.path_length, 9)) for r in res]

    alone = run(1)
    assert run(3) == alone
    assert run(10) == alone


SPIN = RobotConfig(actions=ACTION_SETS["spin-stop"])


def test_standing_still_is_no_candidate() -> None:
    """A wall between robot and goal used to park DWA over spin-stop for good: stop kept
    the heading and the clearance for the whole horizon and outscored every arc."""
    pol = DWAPolicy(SPIN, LIDAR)
    a = pol.act(obs(wall_scan(1.0), 3.0, 0.0))
    stop = SPIN.actions.index((0.0, 0.0))
    assert not pol.last["admissible"][0, stop] and not pol.last["fallback"][0]
    assert SPIN.action_array[a[0], 0] > 0  # an arc along the wall, not stop or a spin


def test_standing_still_is_the_fallback() -> None:
    robot = RobotConfig(actions=((0.2, 0.0), (0.0, 0.0)))
    pol = DWAPolicy(robot, LIDAR)
    a = pol.act(obs(wall_scan(0.4), 3.0, 0.0))  # driving on hits the wall within the horizon
    assert pol.last["fallback"][0] and a[0] == 1


def test_turning_in_place_is_the_recovery_and_keeps_its_direction() -> None:
    v, w = SPIN.action_array[:, 0], SPIN.action_array[:, 1]
    pol = DWAPolicy(SPIN, LIDAR)
    a = pol.act(obs(wall_scan(0.3), 3.0, 0.3))  # boxed in: no arc is admissible
    assert not pol.last["admissible"][0, v > 0].any()
    assert v[a[0]] == 0 and w[a[0]] > 0  # the spin whose end pose faces the goal best
    for phi in (-0.3, -1.0, 0.3, -0.3):  # the other spin now scores better: no dithering
        a = pol.act(obs(wall_scan(0.3), 3.0, phi))
        assert v[a[0]] == 0 and w[a[0]] > 0
    a = pol.act(obs(empty_scan(), 3.0, 0.0))  # free again: it drives
    assert a[0] == 0
    pol.episode_start(np.array([True]))  # a new episode forgets the spin
    a = pol.act(obs(wall_scan(0.3), 3.0, -0.3))
    assert v[a[0]] == 0 and w[a[0]] < 0


def test_table1_choices_are_unchanged_by_the_spin_rules() -> None:
    """The moving-first tier and the moving-only escapes are no-ops for Table 1."""
    rng = np.random.default_rng(11)
    n = 300
    scans = np.full((n, LIDAR.beams), LIDAR.range_max)
    for i in range(n):
        for _ in range(rng.integers(1, 5)):
            b0, width = rng.integers(0, LIDAR.beams), rng.integers(3, 40)
            scans[i, b0 : b0 + width] = rng.uniform(0.2, 2.0)
    o = {
        "scan": scans.astype(np.float32),
        "goal": np.c_[rng.uniform(0.3, 5, n), rng.uniform(-np.pi, np.pi, n)].astype(np.float32),
    }
    # Table 1 with a stop appended: a stop that is never admissible changes nothing else
    plus = RobotConfig(actions=(*ROBOT.actions, (0.0, 0.0)))
    p1, p2 = DWAPolicy(ROBOT, LIDAR), DWAPolicy(plus, LIDAR)
    for _ in range(3):
        a1, a2 = p1.act(o), p2.act(o)
        free = ~p1.last["fallback"]
        np.testing.assert_array_equal(a1[free], a2[free])


def test_dwa_over_spin_stop_drives_to_the_goal() -> None:
    """It used to stand still from the first step (0% success, 0% collisions, path 0)."""
    from daac.eval.factory import policy_for_row
    from daac.eval.runner import run_episodes

    results = run_episodes("open-corner", policy_for_row("dwa-spin-stop"), episodes=4, seed=0)
    assert all(r.outcome != "collision" and r.path_length > 1.0 for r in results)
    assert sum(r.outcome == "success" for r in results) >= 2
