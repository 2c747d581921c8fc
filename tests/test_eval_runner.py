"""The episode runner: outcomes, SPL, episode selection, determinism, recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from _policies import Seeker
from daac.agents.networks import AvoidNet, GoalNet
from daac.compose import DAAC, Composer, TorchQModel
from daac.eval.policy import ComposedPolicy, Policy
from daac.eval.runner import EpisodeResult, frozen_episodes, run_episodes, shortest_length, spl
from daac.sim.builtin import load_scenario

STEP = 0.4 * 0.2  # metres per 'straight' decision (Table 1, dt = 0.2 s)


class Cautious(Seeker):
    """The goal-seeker, but it turns left whenever something is within 0.5 m ahead."""

    name = "cautious"

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        a = super().act(obs)
        scan = obs["scan"]
        mid = scan.shape[1] // 2
        near = scan[:, mid - 15 : mid + 15].min(axis=1) < 0.5
        return np.where(near, 3, a).astype(np.int64)


class Constant:
    """Always the same action."""

    def __init__(self, action: int) -> None:
        self.action = action
        self.name = f"const{action}"
        self.last: dict[str, np.ndarray] = {}

    def reset(self, num: int) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(len(obs["goal"]), self.action, dtype=np.int64)


def write_room(
    tmp: Path,
    name: str = "room",
    bounds: tuple[float, float, float, float] = (-1.0, -1.0, 5.0, 1.0),
    episodes: str = "  - start: [0.0, 0.0, 0.0]\n    goals: [[3.0, 0.0]]\n",
    max_steps: int = 100,
    noise: float = 0.0,
    extra: str = "",
) -> Path:
    """An empty walled room scenario file."""
    path = tmp / f"{name}.yaml"
    path.write_text(
        f"name: {name}\n"
        f"world:\n  bounds: {list(bounds)}\n{extra}"
        f"episodes:\n{episodes}"
        f"max_steps_per_goal: {max_steps}\n"
        f"lidar: {{noise_std: {noise}}}\n"
    )
    return path


def composed(seed: int = 0) -> ComposedPolicy:
    """DAAC over untrained networks (plumbing only)."""
    torch.manual_seed(seed)
    return ComposedPolicy(Composer(TorchQModel(GoalNet()), TorchQModel(AvoidNet()), DAAC()))


def key(r: EpisodeResult) -> tuple:
    return (r.index, r.episode, r.outcome, r.goals_reached, r.steps, r.path_length, r.start)


def test_scripted_policies_are_policies() -> None:
    assert isinstance(Seeker(), Policy)
    assert isinstance(Constant(0), Policy)


def test_goal_straight_ahead_is_reached_with_spl_one(tmp_path: Path) -> None:
    (r,) = run_episodes(write_room(tmp_path), Seeker())
    # reached once within c_reach = 0.3 m of (3, 0): ceil(2.7 / 0.08) = 34 straight steps
    assert r.outcome == "success" and r.goals_reached == 1 and r.num_goals == 1
    assert r.steps == 34
    assert r.path_length == pytest.approx(34 * STEP, abs=1e-9)
    assert r.shortest == pytest.approx(3.0)
    assert r.spl == pytest.approx(1.0)
    assert r.mean_speed == pytest.approx(0.4)
    assert r.min_clearance == pytest.approx(1.0 - 0.177, abs=1e-6)  # the side walls
    assert r.decision_ms >= 0.0 and r.trace is None
    assert (r.scenario, r.policy, r.index, r.seed) == ("room", "seeker", 0, 0)


def test_straight_into_a_wall_is_a_collision(tmp_path: Path) -> None:
    path = write_room(
        tmp_path,
        bounds=(-1.0, -1.0, 2.0, 1.0),
        episodes="  - start: [0.0, 0.0, 0.0]\n    goals: [[-0.5, 0.5]]\n",
    )
    (r,) = run_episodes(path, Constant(0))
    # the disc (r = 0.177 m) touches x = 2 after ceil(1.823 / 0.08) = 23 steps
    assert r.outcome == "collision" and r.goals_reached == 0
    assert r.steps == 23
    assert r.spl == 0.0 and r.min_clearance <= 0.0


def test_reached_goal_then_crash_is_not_a_success(tmp_path: Path) -> None:
    path = write_room(
        tmp_path,
        bounds=(-1.0, -1.0, 2.0, 1.0),
        episodes="  - start: [0.0, 0.0, 0.0]\n    goals: [[1.3, 0.0], [-0.5, 0.5]]\n",
    )
    (r,) = run_episodes(path, Constant(0))
    assert r.outcome == "collision" and r.goals_reached == 1 and r.num_goals == 2
    assert r.spl == 0.0


def test_spinning_times_out(tmp_path: Path) -> None:
    (r,) = run_episodes(write_room(tmp_path, max_steps=50), Constant(3))
    assert r.outcome == "timeout" and r.steps == 50 and r.goals_reached == 0
    assert r.path_length == pytest.approx(50 * 0.1 * 0.2, rel=1e-3)  # 0.1 m/s for 10 s
    assert r.spl == 0.0


def test_goal_sequence_and_trace(tmp_path: Path) -> None:
    path = write_room(
        tmp_path, episodes="  - start: [0.0, 0.0, 0.0]\n    goals: [[2.0, 0.0], [2.0, 0.7]]\n"
    )
    (r,) = run_episodes(path, Seeker(), record=True)
    assert r.outcome == "success" and r.goals_reached == 2
    assert r.shortest == pytest.approx(2.7)
    tr = r.trace
    assert tr is not None
    t = r.steps
    assert tr.pose.shape == (t + 1, 3) and tr.action.shape == (t,) and tr.reward.shape == (t,)
    assert tr.scan.shape == (t + 1, 108) and tr.scan.dtype == np.float32
    assert tr.goal.shape == (t + 1, 2) and tr.goal[0, 0] == pytest.approx(2.0)
    assert tr.goal_index.shape == (t + 1,) and tr.goal_index[0] == 0 and tr.goal_index[-1] == 2
    assert len(tr.reach_steps) == 2 and tr.reach_steps[-1] == t
    assert tr["phi"].shape == (t,)  # what the policy put in policy.last
    assert np.allclose(tr.pose[0], (0, 0, 0)) and np.allclose(tr.goals, [[2, 0], [2, 0.7]])
    steps = np.hypot(*np.diff(tr.pose[:, :2], axis=0).T)
    assert steps.sum() == pytest.approx(r.path_length)
    assert tr.reward.sum() == pytest.approx(r.episode_return)
    assert tr.world.bounds == (-1.0, -1.0, 5.0, 1.0)
    assert (tr.dt, tr.outcome, tr.policy) == (0.2, "success", "seeker")


def test_listed_scenario_runs_each_episode_then_cycles(tmp_path: Path) -> None:
    eps = "".join(
        f"  - start: [0.0, {y}, 0.0]\n    goals: [[{gx}, {y}]]\n"
        for y, gx in ((-0.5, 2.0), (0.0, 3.0), (0.5, 4.0))
    )
    path = write_room(tmp_path, episodes=eps, noise=0.01)
    once = run_episodes(path, Seeker())
    assert [r.index for r in once] == [0, 1, 2] and [r.episode for r in once] == [0, 1, 2]
    assert [r.start[1] for r in once] == [-0.5, 0.0, 0.5]
    many = run_episodes(path, Seeker(), episodes=7, batch=3, record=True)
    assert [r.index for r in many] == list(range(7))
    assert [r.episode for r in many] == [0, 1, 2, 0, 1, 2, 0]
    # repeats differ only by the lidar noise: same path (the seeker ignores the scan) ...
    a, b = many[1], many[4]
    assert (a.steps, a.path_length) == (b.steps, b.path_length)
    assert a.trace is not None and b.trace is not None
    np.testing.assert_array_equal(a.trace.pose, b.trace.pose)
    # ... but other noise draws
    assert not np.array_equal(a.trace.scan, b.trace.scan)


def test_generated_episode_k_depends_only_on_seed_and_k() -> None:
    runs = [
        run_episodes("cluttered", Seeker(), episodes=6, seed=7, batch=b, noise_std=0.0)
        for b in (1, 4, 6)
    ]
    assert [key(r) for r in runs[0]] == [key(r) for r in runs[1]] == [key(r) for r in runs[2]]
    sc = load_scenario("cluttered")
    for r in runs[0]:
        ep = sc.episode(r.index, np.random.default_rng([7, r.index]))
        assert r.start == pytest.approx(ep.start)
        np.testing.assert_allclose(r.goals, ep.goals)
    other = run_episodes("cluttered", Seeker(), episodes=6, seed=8, noise_std=0.0)
    assert [r.start for r in other] != [r.start for r in runs[0]]


def test_same_seed_same_results_with_noise(tmp_path: Path) -> None:
    path = write_room(
        tmp_path,
        episodes="  - start: [0.0, 0.0, 0.0]\n    goals: [[4.5, 0.0]]\n",
        noise=0.05,
        extra="  obstacles:\n    - circle: {center: [2.0, 0.1], radius: 0.2}\n",
    )
    a = run_episodes(path, Cautious(), episodes=6, seed=3, batch=4, record=True)
    b = run_episodes(path, Cautious(), episodes=6, seed=3, batch=4, record=True)
    c = run_episodes(path, Cautious(), episodes=6, seed=4, batch=4, record=True)
    assert [key(r) for r in a] == [key(r) for r in b]
    for x, y in zip(a, b, strict=True):
        assert x.trace is not None and y.trace is not None
        np.testing.assert_array_equal(x.trace.scan, y.trace.scan)
    assert any(
        not np.array_equal(x.trace.scan[0], z.trace.scan[0])  # type: ignore[union-attr]
        for x, z in zip(a, c, strict=True)
    )


def test_frozen_episodes_give_the_same_results() -> None:
    frozen = frozen_episodes("cluttered", 5, seed=11)
    assert frozen.num_episodes == 5 and frozen.name == "cluttered"
    a = run_episodes("cluttered", Cautious(), episodes=5, seed=11, batch=2)
    b = run_episodes(frozen, Cautious(), episodes=5, seed=11, batch=2)
    assert [key(r) for r in a] == [key(r) for r in b]


def test_generated_default_and_zero_episodes() -> None:
    assert run_episodes("goal-training", Seeker(), episodes=0) == []
    res = run_episodes("goal-training", Seeker(), episodes=5)
    assert len(res) == 5 and all(r.outcome == "success" for r in res)


def test_avoid_training_runs_the_avoidance_task() -> None:
    # driving straight in a 7 x 7 m room crashes into something well before 500 steps
    res = run_episodes("avoid-training", Constant(0), episodes=4, seed=3)
    assert [r.outcome for r in res] == ["collision"] * 4
    assert all(r.steps < 500 and r.episode_return < 0 for r in res)
    # a tight circle at the spawn point (clear for 0.7 m) survives the 500-step cap
    res = run_episodes("avoid-training", Constant(3), episodes=4, seed=3)
    assert all(r.outcome == "success" and r.steps == 500 for r in res)
    assert all(r.spl == 0.0 for r in res)


def test_bad_actions_are_reported(tmp_path: Path) -> None:
    class Bad(Constant):
        def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
            return np.array([7] * len(obs["goal"]))

    with pytest.raises(ValueError, match="const0"):
        run_episodes(write_room(tmp_path), Bad(0))


def test_progress_is_reported(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    run_episodes(
        write_room(tmp_path),
        Seeker(),
        episodes=5,
        batch=2,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls == [(k, 5) for k in range(1, 6)]


def test_composed_policy_plumbing(tmp_path: Path) -> None:
    path = write_room(tmp_path, max_steps=25)
    res = run_episodes(path, composed(), episodes=3, batch=2, record=True)
    assert len(res) == 3 and all(r.policy == "daac" for r in res)
    for r in res:
        tr = r.trace
        assert tr is not None
        t = r.steps
        assert tr["lam"].shape == (t,) and tr["v_o"].shape == (t,)
        assert tr["q_g"].shape == (t, 5) and tr["q_o"].shape == (t, 5)
        assert np.all(tr["lam"] >= 0)
        far = tr.goal[:-1, 0] > 0.6  # D_g: closer, lambda is 0
        assert far.any()
        expected = np.exp(np.clip(-4.0 * (tr["v_o"][far] - 1.0), -60, 60))
        np.testing.assert_allclose(tr["lam"][far], expected, rtol=1e-5)  # the goal is > D_g away
        fused = tr["q_g"] + tr["lam"][:, None] * tr["q_o"]
        np.testing.assert_array_equal(np.argmax(fused, axis=1), tr.action)
        assert r.decision_ms > 0.0


def test_spl_and_shortest_helpers() -> None:
    assert shortest_length((0, 0, 1.0), [(3, 4), (3, 0)]) == pytest.approx(9.0)
    assert spl(True, 5.0, 10.0) == 0.5
    assert spl(True, 5.0, 4.0) == 1.0
    assert spl(False, 5.0, 5.0) == 0.0
    assert math.isclose(spl(True, 0.0, 0.0), 1.0)
