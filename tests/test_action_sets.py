"""Action sets as a config value: names, malformed tables, envs, checkpoints that must match."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import daac.envs  # noqa: F401  (registers the envs)
from daac.agents.checkpoint import load_checkpoint, read_json, save_checkpoint
from daac.agents.config import PRESETS
from daac.agents.networks import GoalNet
from daac.errors import DaacInputError
from daac.eval.factory import make_policy
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS, TABLE1, action_set_name, action_table
from daac.sim.config import RobotConfig


def test_named_sets_and_tables() -> None:
    assert action_table("table1") == TABLE1 == RobotConfig().actions
    spin = action_table("spin-stop")
    assert spin[:5] == TABLE1  # a Table 1 network's actions stay valid in it
    assert (0.0, 0.0) in spin and any(v == 0 and w != 0 for v, w in spin)
    assert action_table([[0.3, 0.0], [0.0, 1.0]]) == ((0.3, 0.0), (0.0, 1.0))
    assert action_set_name(spin) == "spin-stop" and action_set_name([[1.0, 1.0]]) is None


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("spin-stp", "did you mean 'spin-stop'"),
        ([[0.1]], "malformed action set"),
        ([], "malformed action set"),
        ([[0.1, float("nan")]], "malformed action set"),
        ([["fast", 0.0]], "malformed action set"),
        (3, "malformed action set"),
    ],
)
def test_unknown_or_malformed_action_set_is_one_clear_error(spec: object, match: str) -> None:
    with pytest.raises(DaacInputError, match=match) as e:
        gym.make("daac/GoalReaching-v0", action_set=spec)
    assert "action_set" in str(e.value)


def test_envs_take_the_action_set() -> None:
    env = gym.make("daac/ObstacleAvoidance-v0", action_set="spin-stop")
    assert env.action_space.n == len(ACTION_SETS["spin-stop"])
    env.reset(seed=0)
    pose = env.unwrapped.core.sim.pose[0].copy()
    env.step(5)  # stop
    assert np.allclose(env.unwrapped.core.sim.pose[0], pose)
    vec = gym.make_vec(
        "daac/GoalReaching-v0", num_envs=2, vectorization_mode="vector_entry_point",
        action_set="spin-stop",
    )  # fmt: skip
    assert vec.single_action_space.n == 8
    assert PRESETS["fast_goal_spin"].env_kwargs["action_set"] == "spin-stop"
    assert PRESETS["fast_goal"].env_kwargs.get("action_set") is None  # paper presets: Table 1


def test_checkpoint_of_another_action_table_is_refused_naming_both(tmp_path: Path) -> None:
    spin = np.asarray(ACTION_SETS["spin-stop"])
    save_checkpoint(tmp_path / "g", GoalNet(num_actions=8), {"actions": spin})
    load_checkpoint(tmp_path / "g", expect_actions=spin)  # the same table loads
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(tmp_path / "g", expect_actions=C.ACTIONS)
    msg = str(e.value)
    assert "model.json" in msg and "actions" in msg
    assert "(0, 0.6)" in msg and "(0.1, -0.3)]" in msg  # the checkpoint's table and the env's
    # the shipped Table 1 skills refuse to drive a spin-stop robot
    with pytest.raises(DaacInputError, match="differs from the env's"):
        make_policy("daac", robot=RobotConfig(actions=ACTION_SETS["spin-stop"]))


def test_a_checkpoint_recording_no_table_drives_table1_only(tmp_path: Path) -> None:
    """``actions: null`` (older checkpoints) means Table 1, not "any table of its size"."""
    save_checkpoint(tmp_path / "old5", GoalNet(num_actions=5), {})  # actions stored as null
    save_checkpoint(tmp_path / "old8", GoalNet(num_actions=8), {})
    assert read_json(tmp_path / "old5" / "model.json", "meta")["actions"] is None
    load_checkpoint(tmp_path / "old5", expect_actions=C.ACTIONS)  # Table 1: loads
    custom = [[0.3, 0.0], [0.2, 0.5], [0.2, -0.5], [0.0, 1.0], [0.0, -1.0]]  # 5, not Table 1
    for ckpt, table in (("old5", custom), ("old8", ACTION_SETS["spin-stop"])):
        with pytest.raises(DaacInputError) as e:
            load_checkpoint(tmp_path / ckpt, expect_actions=table)
        msg = str(e.value)
        assert f"{ckpt}/model.json" in msg and "actions" in msg and "Table 1" in msg
        assert f"({table[-1][0]:g}, {table[-1][1]:g})]" in msg  # the env's table
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(tmp_path / "old5", expect_actions=custom)
    assert "[(0.4, 0), " in str(e.value) and "(0.1, -0.3)]" in str(e.value)  # and Table 1


class Stopper:
    """Declares the spin-stop robot and always stops (action 5)."""

    name = "stopper"
    actions = ACTION_SETS["spin-stop"]

    def __init__(self) -> None:
        self.last: dict[str, np.ndarray] = {}

    def reset(self, num: int) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(len(obs["scan"]), 5, dtype=np.int64)


def test_the_runner_drives_the_robot_the_policy_declares() -> None:
    from daac.eval.runner import run_episodes

    (r,) = run_episodes("open-corner", Stopper(), episodes=1, record=True)
    assert r.outcome == "timeout" and r.path_length == 0.0  # stopped in place, no crash
    assert r.trace is not None and np.allclose(r.trace.pose[-1], r.trace.pose[0])


def test_the_spin_setup_resolves_to_skills_trained_on_spin_stop() -> None:
    from daac.agents.pretrained import load_weights
    from daac.eval.factory import policy_for_row
    from daac.eval.setups import BENCH_ROWS, setup_named

    st = setup_named("spin")
    assert (st.goal_weights, st.avoid_weights, st.action_set) == (
        "goal-spin",
        "avoid-spin",
        "spin-stop",
    )
    spin = np.asarray(ACTION_SETS["spin-stop"])
    for name in ("goal-spin", "avoid-spin"):
        net, meta = load_weights(name, expect_actions=spin)  # trained on spin-stop...
        assert np.array_equal(meta["actions"], spin) and net.num_actions == len(spin)
        with pytest.raises(DaacInputError, match="actions"):  # ...and refused on Table 1
            load_weights(name, expect_actions=C.ACTIONS)
    pol = make_policy("daac", setup="spin")
    assert pol.actions == ACTION_SETS["spin-stop"] and set(pol.weights) == {"goal", "avoid"}
    stop = ACTION_SETS["spin-stop"].index((0.0, 0.0))
    assert pol.composer.exclude == (stop,) and pol.hold_turn  # type: ignore[attr-defined]
    alone = make_policy("avoid", setup="spin")  # a skill alone runs as trained
    assert alone.composer.exclude == () and not alone.hold_turn  # type: ignore[attr-defined]
    assert {"daac-spin", "daac-spin+shield"} <= set(BENCH_ROWS)
    row = policy_for_row("daac-spin+shield")
    assert row.name == "daac-spin+shield" and row.actions == ACTION_SETS["spin-stop"]
    assert row.shield.can_stay  # type: ignore[attr-defined]  # its escape: stand still
    with pytest.raises(DaacInputError, match="spin"):  # a typo names the nearest setup
        setup_named("spn")


def test_the_spin_skills_pass_reduced_bars() -> None:
    """Unseen seeds (2026121x): the Goal skill alone reaches its goals on short paths and
    the Avoidance skill alone survives its rooms while still driving."""
    from daac.eval.metrics import summarize
    from daac.eval.runner import run_episodes

    res = run_episodes(
        "goal-training", make_policy("goal", setup="spin"), episodes=100, seed=20261212
    )
    assert summarize(res)["success_rate"] >= 0.99
    assert sum(r.path_length for r in res) / sum(r.shortest for r in res) <= 1.25
    res = run_episodes(
        "avoid-training", make_policy("avoid", setup="spin"), episodes=100, seed=20261213
    )
    s = summarize(res)
    assert s["success_rate"] >= 0.90  # 500 steps without a crash
    assert s["mean_speed"] >= 0.15  # m/s: it drives, not just stands or spins


def test_the_pqn_spin_avoid_skill_survives_and_drives() -> None:
    """avoid-spin-pqn (pqn_avoid_spin_move) alone on unseen rooms (seed 20261213): it
    survives and drives faster than avoid-spin's ~0.17 m/s (the declared floor is 0.20 on
    the 300 validation rooms; 0.198 on these 100)."""
    from dataclasses import replace

    from daac.eval.metrics import summarize
    from daac.eval.runner import run_episodes
    from daac.eval.setups import setup_named

    setup = replace(setup_named("spin"), avoid_weights="avoid-spin-pqn")
    res = run_episodes(
        "avoid-training", make_policy("avoid", setup=setup), episodes=100, seed=20261213
    )
    s = summarize(res)
    assert s["success_rate"] >= 0.95
    assert s["mean_speed"] >= 0.18


def test_a_setup_that_never_stops_leaves_stop_out_of_the_argmax(tmp_path: Path) -> None:
    """may_stop=False: eq. (17) skips the stop, in torch and in the exported runtime alike."""
    import dataclasses

    from daac.eval.export import export_navigator
    from daac.eval.setups import setup_named
    from daac.runtime import Navigator

    rng = np.random.default_rng(5)
    n = 2000
    scan = rng.uniform(0.06, 2.0, (n, 108)).astype(np.float32)
    scan[: n // 2] = rng.uniform(0.06, 0.5, (n // 2, 108))  # close obstacles: high lambda
    goal = np.c_[rng.uniform(0, 6, n), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)
    stop = ACTION_SETS["spin-stop"].index((0.0, 0.0))
    plain = dataclasses.replace(setup_named("spin"), may_stop=True, hold_turn=False)
    free = make_policy("daac", setup=plain).composer.decide(scan, goal)  # type: ignore[attr-defined]
    never = dataclasses.replace(plain, may_stop=False)
    composer = make_policy("daac", setup=never).composer  # type: ignore[attr-defined]
    assert composer.exclude == (stop,)
    want = composer.decide(scan, goal)
    assert (free.action == stop).sum() > 0 and (want.action == stop).sum() == 0
    others = free.action != stop  # where stop was not the best, nothing changes
    np.testing.assert_array_equal(want.action[others], free.action[others])
    assert np.isneginf(want.q[:, stop]).all()

    folder = export_navigator(tmp_path / "nav", never, setup_name="spin")
    nav = Navigator.load(folder, backend="numpy")
    assert nav.meta["exclude_actions"] == [stop]
    assert nav.meta["source"]["goal_weights"] == "goal-spin"  # the setup's own Goal network
    got = nav.decide(scan, goal)
    assert (got.action == stop).sum() == 0 and np.mean(got.action == want.action) >= 0.999
    assert all(nav.act(scan[i], goal[i]) == got.action[i] for i in range(0, n, 100))
    with pytest.raises(DaacInputError, match="exclude"):
        composer.exclude = (99,)
        composer.decide(scan[:1], goal[:1])


class _TurnTowards:
    """A Goal skill that prefers the in-place turn towards the goal's side (phi > 0: left),
    or driving straight when the goal is straight ahead (|phi| < 0.05)."""

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.zeros((len(obs), 8))
        phi = obs[:, 1]
        q[:, 6] = np.where(phi > 0, 2.0, 1.0)  # (0, +0.6): left
        q[:, 7] = np.where(phi > 0, 1.0, 2.0)  # (0, -0.6): right
        q[:, 0] = np.where(np.abs(phi) < 0.05, 3.0, 0.0)
        return q, q.max(axis=1)


def test_held_turns_keep_their_direction_until_the_robot_moves() -> None:
    from daac.compose import Composer, GoalOnly
    from daac.eval.policy import ComposedPolicy, episode_start

    def run(hold: bool, phis: list[float]) -> list[int]:
        pol = ComposedPolicy(
            Composer(_TurnTowards(), None, GoalOnly()),
            actions=ACTION_SETS["spin-stop"],
            hold_turn=hold,
        )
        pol.reset(1)
        out = []
        for phi in phis:
            if np.isnan(phi):
                episode_start(pol, np.array([True]))
                continue
            o = {"scan": np.full((1, 108), 4.0), "goal": np.array([[2.0, phi]])}
            out.append(int(pol.act(o)[0]))
        return out

    flip = [0.1, -0.1, 0.1, -0.1]
    assert run(False, flip) == [6, 7, 6, 7]  # memoryless: left, right, left on the spot
    assert run(True, flip) == [6, 6, 6, 6]  # held: it keeps turning left
    assert run(True, [0.1, 0.0, -0.1]) == [6, 0, 7]  # a move frees the other direction
    assert run(True, [0.1, float("nan"), -0.1]) == [6, 7]  # so does a new episode
    with pytest.raises(ValueError, match="in-place turns"):
        ComposedPolicy(Composer(_TurnTowards(), None, GoalOnly()), actions=TABLE1, hold_turn=True)


def test_export_refuses_a_setup_with_memory(tmp_path: Path) -> None:
    import dataclasses

    from daac.eval.export import export_navigator
    from daac.eval.setups import setup_named

    held = dataclasses.replace(setup_named("spin"), hold_turn=True)
    with pytest.raises(DaacInputError, match="hold_turn"):
        export_navigator(tmp_path / "nav", held)


class _ForwardThenTurn:
    """A Goal skill that always wants to drive straight (a1); its second choice is the
    in-place turn towards the goal's side (phi > 0: left), its third the other turn."""

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.zeros((len(obs), 8))
        phi = obs[:, 1]
        q[:, 0] = 3.0
        q[:, 6] = np.where(phi > 0, 2.0, 1.0)  # (0, +0.6): left
        q[:, 7] = np.where(phi > 0, 1.0, 2.0)  # (0, -0.6): right
        return q, q.max(axis=1)


def test_a_held_turn_follows_the_action_the_shield_ran() -> None:
    """Facing a wall, the shield replaces the policy's straight a1 by an in-place turn. The
    held direction is the turn that ran: before, ``hold_turn`` remembered its own pick (a1,
    no turn), so the next step's shield turned the other way, left-right on the spot."""
    from daac.compose import Composer, GoalOnly
    from daac.eval.policy import ComposedPolicy
    from daac.safety.policy import ShieldedPolicy
    from daac.sim.config import LidarConfig

    robot = RobotConfig(actions=ACTION_SETS["spin-stop"])
    lidar = LidarConfig()
    c = np.cos(lidar.angles)
    wall = np.where(c > 1e-9, 0.26 / np.maximum(c, 1e-9), np.inf)  # 0.26 m ahead
    scan = np.minimum(wall, lidar.range_max)[None].astype(np.float32)

    def run(hold: bool, phis: list[float]) -> list[int]:
        inner = ComposedPolicy(
            Composer(_ForwardThenTurn(), None, GoalOnly()), actions=robot.actions, hold_turn=hold
        )
        pol = ShieldedPolicy(inner, robot, lidar)
        pol.reset(1)
        out = []
        for phi in phis:
            out.append(int(pol.act({"scan": scan, "goal": np.array([[2.0, phi]])})[0]))
            assert pol.last["override"][0]  # a1 never runs into the wall
        return out

    flip = [0.1, -0.1, 0.1]
    assert run(False, flip) == [6, 7, 6]  # memoryless: left, right, left on the spot
    assert run(True, flip) == [6, 6, 6]  # the turn the shield ran is held


def test_the_spin_setup_behind_the_shield_does_not_depend_on_the_batch_size() -> None:
    """Two memories per robot (the held turn, told what ran; the shield's plan), each
    cleared at episode_start: with noise off, episode k is the same at any --batch."""
    from daac.eval.runner import run_episodes

    def run(batch: int) -> list[tuple]:
        pol = make_policy("daac", setup="spin", shield=True)
        res = run_episodes("cluttered", pol, episodes=6, seed=11, batch=batch, noise_std=0.0)
        return [(r.index, r.outcome, r.steps, round(r.path_length, 9)) for r in res]

    alone = run(1)
    assert run(4) == alone


def test_the_spin_avoid_presets_train_on_spin_stop_with_a_2m_lidar() -> None:
    """pqn_avoid_spin(_move): the fast trainer's LayerNorm preset on spin-stop, in the seek
    recipe's rooms and scan; only _move weights eq. (12)'s motion term (docs/TRAINING.md)."""
    from daac.agents.pqn import env_config
    from daac.agents.pqn_config import PQN_PRESETS
    from daac.agents.vecenv import make_vector_env

    plain, move = PQN_PRESETS["pqn_avoid_spin"], PQN_PRESETS["pqn_avoid_spin_move"]
    assert plain.network == PQN_PRESETS["pqn_avoid_ln"].network
    assert plain.env_kwargs.get("motion_weight", C.MOTION_WEIGHT) == 1.0
    assert move.env_kwargs["motion_weight"] == 2.0
    assert {k: v for k, v in move.env_kwargs.items() if k != "motion_weight"} == plain.env_kwargs
    envs = make_vector_env(env_config(move, 2))
    try:
        assert envs.single_action_space.n == len(ACTION_SETS["spin-stop"])
        assert envs.single_observation_space.high.max() == pytest.approx(C.D_L)
        assert envs.unwrapped.task.motion_weight == 2.0
    finally:
        envs.close()
