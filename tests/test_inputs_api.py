"""Python API: bad input is one DaacInputError, and Gymnasium / SB3 conventions hold (issue 11)."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import daac.envs  # noqa: F401  (registers the ids)
from daac.compose import DAAC, Composer, FixedLambda, GoalOnly
from daac.envs import GoalReachingEnv, GoalReachingVectorEnv, ObstacleAvoidanceEnv
from daac.envs.config import TaskConfig
from daac.errors import DaacInputError
from daac.eval.factory import make_policy
from daac.eval.runner import run_episodes
from daac.eval.setups import SETUPS

GOAL_ID, AVOID_ID = "daac/GoalReaching-v0", "daac/ObstacleAvoidance-v0"


@pytest.mark.parametrize("action", [np.array([1, 2]), None, "1", 1.5, True, -1, 5])
def test_env_step_bad_action(action: object) -> None:
    env = GoalReachingEnv()
    env.reset(seed=0)
    with pytest.raises(DaacInputError, match=r"action: got .*expected an integer in \[0, 5\)"):
        env.step(action)


def test_env_step_accepts_numpy_ints() -> None:
    env = GoalReachingEnv()
    env.reset(seed=0)
    env.step(np.int64(2))
    env.step(np.array(1))


def test_step_before_reset_is_refused_single_and_vector() -> None:
    with pytest.raises(gym.error.ResetNeeded):
        GoalReachingEnv().step(0)
    venv = GoalReachingVectorEnv(num_envs=3)
    with pytest.raises(DaacInputError, match="reset"):
        venv.step(np.zeros(3, dtype=np.int64))


class _Q:
    def __init__(self, a: int = 5, value: float = 0.0) -> None:
        self.a, self.value = a, value

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(obs)
        return np.full((n, self.a), self.value), np.full(n, self.value)


@pytest.mark.parametrize(
    ("scan", "goal"),
    [
        (np.ones((3, 108)), np.ones((1, 2))),  # a (3,108) scan with a (1,2) goal must not broadcast
        (np.ones((0, 108)), np.ones((0, 2))),  # empty batch
        (np.ones((2, 108)), np.ones((2, 3))),
        (np.ones((2, 3, 4)), np.ones((2, 2))),
        ("scan", np.ones((1, 2))),
    ],
)
def test_composer_decide_wrong_shapes(scan: object, goal: object) -> None:
    c = Composer(_Q(), _Q(), DAAC())
    with pytest.raises(DaacInputError):
        c.decide(scan, goal)  # type: ignore[arg-type]


@pytest.mark.parametrize("setup", ["seek", "ensemble"])  # one network; the default's three
def test_scan_of_another_beam_count_is_refused_not_a_torch_error(setup: str) -> None:
    composer = make_policy("daac", setup=setup).composer  # type: ignore[attr-defined]
    with pytest.raises(DaacInputError, match=r"avoid network input: got shape \(2, 50\)"):
        composer.decide(np.ones((2, 50)), np.ones((2, 2)))


def test_nan_q_values_are_refused_not_action_0() -> None:
    c = Composer(_Q(value=math.nan), _Q(), GoalOnly())
    with pytest.raises(DaacInputError, match="NaN"):
        c.decide(np.ones((1, 108)), np.ones((1, 2)))


@pytest.mark.parametrize("d_l", [-1.0, 0.0, math.nan, math.inf])
def test_composer_bad_d_l(d_l: float) -> None:
    with pytest.raises(DaacInputError, match="d_l"):
        Composer(_Q(), _Q(), DAAC(), d_l=d_l)


@pytest.mark.parametrize(
    "make",
    [
        lambda: DAAC(k_d=math.nan),
        lambda: DAAC(c_t=math.inf),
        lambda: DAAC(d_close=-1.0),
        lambda: FixedLambda(math.nan),
        lambda: FixedLambda(-1.0),
    ],
)
def test_rule_constants_must_be_finite(make: object) -> None:
    with pytest.raises(DaacInputError):
        make()  # type: ignore[operator]


@pytest.mark.parametrize(
    "kw", [{"crash_range": math.inf}, {"c_reach": math.nan}, {"max_episode_steps": 2.5}]
)
def test_task_config_refuses_nan_inf(kw: dict) -> None:
    with pytest.raises(DaacInputError, match=next(iter(kw))):
        TaskConfig(**kw)


@pytest.mark.parametrize("kw", [{"seed": -3}, {"seed": None}, {"episodes": 2.5}, {"batch": 0}])
def test_run_episodes_bad_arguments(kw: dict) -> None:
    with pytest.raises(DaacInputError, match=next(iter(kw))):
        run_episodes("open-corner", make_policy("goal"), **kw)


def test_avoid_weights_of_the_wrong_kind() -> None:
    with pytest.raises(DaacInputError, match=r"--avoid-weights.*'goal' is a goal network"):
        make_policy("daac", avoid_weights="goal")


@pytest.mark.parametrize("setup", ["seek", "ensemble"])  # one network; the default's three
def test_lidar_beams_checked_before_the_run(setup: str) -> None:
    from daac.sim.config import LidarConfig

    avoid = SETUPS[setup].avoid_weights
    with pytest.raises(DaacInputError, match=f"360 beams but the {avoid} network takes 108"):
        make_policy("daac", setup=setup, lidar=LidarConfig(beams=360))
    with pytest.warns(UserWarning, match="field of view"):
        make_policy("daac", setup=setup, lidar=LidarConfig(fov=2 * math.pi, range_max=30.0))


# -- a rule that weighs one skill loads only that one ----------------------------------------


def test_goal_policy_loads_no_avoidance_network() -> None:
    from daac.sim.config import LidarConfig

    # a missing or wrong-kind avoid net, or a lidar no Avoidance network takes: none matters
    for bad in ("/no/such/avoid-net", "goal"):
        policy = make_policy("goal", avoid_weights=bad, lidar=LidarConfig(beams=360))
        assert policy.composer.avoid is None  # type: ignore[attr-defined]
        assert set(policy.weights) == {"goal"}  # type: ignore[attr-defined]
    with pytest.raises(DaacInputError, match="--avoid-weights"):  # daac does need it
        make_policy("daac", avoid_weights="/no/such/avoid-net")


def test_avoid_policy_loads_no_goal_network() -> None:
    policy = make_policy("avoid", setup="seek", goal_weights="/no/such/goal-net")
    assert policy.composer.goal is None  # type: ignore[attr-defined]
    assert set(policy.weights) == {"avoid"}  # type: ignore[attr-defined]
    with pytest.raises(DaacInputError, match="--goal-weights"):
        make_policy("qd", goal_weights="/no/such/goal-net")


def test_goal_only_without_avoid_net_decides_as_with_it() -> None:
    both = make_policy("qd", setup="seek").composer  # type: ignore[attr-defined]
    alone = make_policy("goal").composer  # type: ignore[attr-defined]
    with_avoid = Composer(both.goal, both.avoid, GoalOnly(), d_l=alone.d_l)
    rng = np.random.default_rng(0)
    scan = rng.uniform(0.1, 4.0, (500, 108))
    goal = np.column_stack([rng.uniform(0, 6, 500), rng.uniform(-np.pi, np.pi, 500)])
    a, b = alone.decide(scan, goal), with_avoid.decide(scan, goal)
    np.testing.assert_array_equal(a.action, b.action)
    np.testing.assert_array_equal(a.q, b.q)
    assert np.isnan(a.v_o).all() and np.isnan(a.q_o).all()  # not computed, never made up


def test_goal_policy_trace_has_no_avoid_arrays_and_renders(tmp_path: Path) -> None:
    from daac.viz.timeline import plot_timeline

    r = run_episodes("open-corner", make_policy("goal"), episodes=1, record=True)[0]
    assert "v_o" not in r.trace.policy_data and "lam" in r.trace.policy_data
    assert plot_timeline(r, tmp_path / "t.png").stat().st_size > 0


@pytest.mark.parametrize("rule", [DAAC(), FixedLambda(0.5)])
def test_composer_without_a_skill_its_rule_weighs(rule: object) -> None:
    with pytest.raises(DaacInputError, match="weighs the avoid skill"):
        Composer(_Q(), None, rule)  # type: ignore[arg-type]
    with pytest.raises(DaacInputError, match="weighs the goal skill"):
        Composer(None, _Q(), GoalOnly())
    Composer(_Q(), None, FixedLambda(0.0)).decide(np.ones((2, 108)), np.ones((2, 2)))


# -- Gymnasium / SB3 conventions -----------------------------------------------------------


def _episode_length(env: gym.Env, action: int = 3) -> tuple[int, dict]:
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            return n, info


def test_spec_max_episode_steps_is_set_at_registration() -> None:
    assert gym.spec(GOAL_ID).max_episode_steps == 250
    assert gym.spec(AVOID_ID).max_episode_steps == 500
    assert gym.make(GOAL_ID).spec.max_episode_steps == 250


def test_gym_make_max_episode_steps_truncates_at_n() -> None:
    n, info = _episode_length(gym.make(GOAL_ID, max_episode_steps=400))
    assert n == 400 and info["is_success"] is False  # circling (action 3) never reaches it
    n, info = _episode_length(gym.make(AVOID_ID, max_episode_steps=40))
    assert n == 40 and info["is_success"] is True  # survived = success


def test_constructor_max_episode_steps() -> None:
    assert _episode_length(GoalReachingEnv(max_episode_steps=400))[0] == 400
    assert _episode_length(ObstacleAvoidanceEnv(max_episode_steps=30))[0] == 30


def test_is_success_in_vector_infos() -> None:
    venv = GoalReachingVectorEnv(num_envs=2, max_episode_steps=5)
    venv.reset(seed=0)
    for _ in range(5):
        _, _, _, trunc, infos = venv.step(np.array([3, 3]))
    assert trunc.all() and not infos["final_info"]["is_success"].any()


def test_training_progress_off_a_terminal_is_lines_and_avoid_counts_survived(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from daac.agents.runlog import ProgressBar

    with ProgressBar(10, 0, True, survive=True) as bar:
        bar.last_draw = -1e9  # due now
        bar.show(4, [1.0, 2.0], ["timeout", "collision", "timeout", "timeout"], 0.5, (10.0, 99.0))
    err = capsys.readouterr().err
    assert "train: episodes 4/10" in err and "surv100 75%" in err and "\x1b[" not in err
