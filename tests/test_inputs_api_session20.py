"""Python API, session 20: what an adversarial review of the envs and policies found.

Each test is a snippet of REVIEW.md's: bad input to a policy or an env is one
DaacInputError naming the argument, never a wrong result without a word.
"""

from __future__ import annotations

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.eval.factory import make_policy

GOOD_SCAN = np.full((2, 108), 2.0)
GOOD_GOAL = np.array([[3.0, 0.1], [2.0, 0.5]])


# -- the e2e policy checks its observations as the composer does ----------------------------


@pytest.mark.parametrize(
    ("scan", "goal", "match"),
    [
        (np.full((2, 108), np.nan), GOOD_GOAL, "finite"),  # was action 0, silently
        (np.full((2, 108), -1.0), GOOD_GOAL, "beam 0 reads -1"),
        (GOOD_SCAN, np.array([[1.0, 10.0], [1.0, 0.0]]), "phi_g 10 rad"),  # degrees?
        ("x", GOOD_GOAL, "not real numbers"),  # was numpy's ValueError
        (np.full((2, 50), 2.0), GOOD_GOAL, r"shape \(N, 108\)"),  # was a torch RuntimeError
        (GOOD_SCAN, np.ones((3, 2)), r"shape \(2, 2\)"),
    ],
)
def test_e2e_act_refuses_what_the_composer_refuses(scan: object, goal: object, match: str) -> None:
    policy = make_policy("e2e")
    policy.reset(2)
    with pytest.raises(DaacInputError, match=match):
        policy.act({"scan": scan, "goal": goal})  # type: ignore[dict-item]


def test_e2e_act_on_good_observations_is_unchanged() -> None:
    policy = make_policy("e2e")
    policy.reset(2)
    a = policy.act({"scan": GOOD_SCAN, "goal": GOOD_GOAL})
    assert a.dtype == np.int64 and a.shape == (2,)
    one = policy.act({"scan": GOOD_SCAN[0], "goal": GOOD_GOAL[0]})  # one row (k,) is promoted
    assert one.tolist() == a[:1].tolist()


# -- reset(options=...) picks the episode asked, or says why it can't -----------------------


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"episode": 5}, r"options\.episode: got 5 .*in \[0, 1\)"),  # wrapped round to 0
        ({"episode": -1}, r"options\.episode: got -1"),
        ({"episode": 0.5}, r"options\.episode: got 0\.5"),  # was cut to 0
        ({"episode": True}, r"options\.episode: got True"),
        ({"episode": "x"}, r"options\.episode: got 'x'"),  # was int()'s ValueError
        ({"episdoe": 0}, r"did you mean 'episode'"),  # was ignored
        ({"episodes": [0]}, r"did you mean 'episode'"),  # the vector env's key
        ([1], r"options: got list"),
    ],
)
def test_single_env_reset_options(options: object, match: str) -> None:
    from daac.envs import NavigationEnv

    with pytest.raises(DaacInputError, match=match):
        NavigationEnv().reset(seed=0, options=options)  # type: ignore[arg-type]


def test_a_generated_scenario_has_no_episode_to_pick() -> None:
    from daac.envs import GoalReachingEnv

    with pytest.raises(DaacInputError, match="'goal-training' draws each episode"):
        GoalReachingEnv().reset(seed=0, options={"episode": 3})


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"episodes": [0]}, r"got \[0\] \(expected 3 whole numbers"),  # was an IndexError
        ({"episodes": [0, 0, 9]}, r"got \[0, 0, 9\]"),  # wrapped round
        ({"episodes": [0.5, 0, 0]}, r"got \[0\.5, 0, 0\]"),  # was cut to 0
        ({"episodes": [[0], [0, 0], 0]}, "episodes"),  # ragged
        ({"episode": 0}, r"did you mean 'episodes'"),  # the single env's key, was ignored
    ],
)
def test_vector_env_reset_options(options: object, match: str) -> None:
    from daac.envs import NavigationVectorEnv

    with pytest.raises(DaacInputError, match=match):
        NavigationVectorEnv(num_envs=3).reset(seed=0, options=options)  # type: ignore[arg-type]


def test_valid_and_unknown_options_still_reset() -> None:
    from daac.envs import NavigationEnv, NavigationVectorEnv

    a, _ = NavigationEnv().reset(seed=0, options={"episode": 0})
    b, _ = NavigationEnv().reset(seed=0, options={"something_else": 1})
    np.testing.assert_array_equal(a["goal"], b["goal"])
    obs, _ = NavigationVectorEnv(num_envs=2).reset(seed=0, options={"episodes": np.array([0, 0])})
    np.testing.assert_array_equal(obs["goal"][0], a["goal"])


# -- the native vector env's constructor and seeds ------------------------------------------


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"num_envs": 2.5}, "num_envs"),  # ran 2 robots
        ({"num_envs": "3"}, "num_envs"),  # ran 3
        ({"num_envs": True}, "num_envs"),  # ran 1
        ({"num_envs": 0}, "num_envs"),  # was BatchSim's "num must be >= 1"
        ({"num_envs": 2, "world_pool": 2.5}, "world_pool"),
        ({"num_envs": 2, "world_pool": -1}, "world_pool"),  # was accepted
        ({"num_envs": 2, "parallel": "no"}, "parallel"),  # truthy: ran threaded
    ],
)
def test_vector_env_arguments(kw: dict, field: str) -> None:
    from daac.envs import ObstacleAvoidanceVectorEnv

    with pytest.raises(DaacInputError, match=f"^{field}: got"):
        ObstacleAvoidanceVectorEnv(scenario="cluttered", **kw)


@pytest.mark.parametrize("seed", [[], [1, 2], [1, -2, 3], [1, 2.5, 3], (1, True, 3)])
def test_vector_env_seed_lists_of_the_wrong_kind(seed: object) -> None:
    from daac.envs import GoalReachingVectorEnv

    with pytest.raises(DaacInputError, match=r"^seed: .*a list of 3 of them"):
        GoalReachingVectorEnv(num_envs=3).reset(seed=seed)  # type: ignore[arg-type]


def test_vector_env_seed_lists_seed_every_entry() -> None:
    from daac.envs import GoalReachingVectorEnv

    def first(seed: object, n: int = 3) -> np.ndarray:
        return GoalReachingVectorEnv(num_envs=n).reset(seed=seed)[0]  # type: ignore[arg-type]

    assert not np.array_equal(first([1, 2, 3]), first([1, 9, 9]))  # only seed[0] counted
    np.testing.assert_array_equal(first([1, 2, 3]), first([1, 2, 3]))
    np.testing.assert_array_equal(first([7], 1), first(7, 1))  # one robot: its seed as an int


# -- the envs' lidar options are numbers: the env checks them, not only the trainer ----------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"noise_std": "0.1"}, r"^noise_std: got '0\.1' \(expected a number >= 0 m\)"),  # TypeError
        ({"noise_std": True}, r"^noise_std: got True"),  # ran with 1 m of noise
        ({"lidar_range": "2"}, r"^lidar_range: got '2' \(expected a number of metres\)"),
        ({"lidar_range": True}, r"^lidar_range: got True"),  # ran with a 1 m lidar
    ],
)
@pytest.mark.parametrize("vector", [False, True])
def test_lidar_options_of_the_wrong_type(kw: dict, match: str, vector: bool) -> None:
    from daac.envs import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv

    with pytest.raises(DaacInputError, match=match):
        ObstacleAvoidanceVectorEnv(num_envs=2, **kw) if vector else ObstacleAvoidanceEnv(**kw)


# -- DWA refuses what the composed policies refuse; a beam with no return stays allowed ------


@pytest.mark.parametrize(
    ("scan", "goal", "match"),
    [
        (GOOD_SCAN, np.full((2, 2), np.nan), "^goal: .*finite"),  # was action 0
        (GOOD_SCAN, np.array([[np.inf, 0.0], [1.0, 0.0]]), "^goal: .*finite"),
        # was reshaped to (3, 2) without a word
        (np.full((3, 108), 2.0), np.ones((2, 3)), r"^goal: got shape \(2, 3\) beside 3"),
        ("x", GOOD_GOAL, "^scan: .*not real numbers"),  # was numpy's ValueError
        (np.ones((2, 108), bool), GOOD_GOAL, "booleans"),  # ran as 1 m ranges
        (np.full((2, 50), 2.0), GOOD_GOAL, r"^scan: got shape \(2, 50\)"),
        (np.full((2, 108), -1.0), GOOD_GOAL, "beam 0 reads -1"),
        (GOOD_SCAN, np.array([[3.0, 30.0], [2.0, 0.5]]), "phi_g 30 rad"),
    ],
)
def test_dwa_act_refuses_bad_observations(scan: object, goal: object, match: str) -> None:
    policy = make_policy("dwa")
    policy.reset(len(np.asarray(goal)))
    with pytest.raises(DaacInputError, match=match):
        policy.act({"scan": scan, "goal": goal})  # type: ignore[dict-item]


def test_dwa_reads_nan_and_inf_beams_as_no_return() -> None:
    policy = make_policy("dwa")
    policy.reset(2)
    empty = np.where(np.arange(108) % 2, np.nan, np.inf)[None].repeat(2, 0)
    far = np.full((2, 108), 4.0)  # the lidar's range_max: no return either
    a = policy.act({"scan": empty, "goal": GOOD_GOAL})
    policy.reset(2)
    assert a.tolist() == policy.act({"scan": far, "goal": GOOD_GOAL}).tolist()


# -- make_policy's arguments of the wrong kind ----------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"name": None}, r"unknown policy 'None'"),  # was difflib's TypeError
        ({"name": 3}, r"unknown policy '3'"),
        ({"name": "fixed", "lam": "1"}, r"^lam: got '1'"),  # was "Unknown format code 'g'"
        ({"name": "daac", "shield": 0}, r"^shield: got int 0"),  # was a shielded policy
        ({"name": "daac", "shield": "no"}, r"^shield: got str 'no'"),
        ({"name": "dwa", "robot": "turtlebot"}, r"^robot: got str"),  # was an AttributeError
        ({"name": "daac", "lidar": 108}, r"^lidar: got int 108"),
        ({"name": "daac", "setup": None}, r"^setup: got NoneType"),  # was an AttributeError
        ({"name": "daac", "planner": "astar", "planner_config": "x"}, r"^planner_config: got"),
        ({"name": "daac", "weights_dir": 3}, r"^weights_dir: got int 3"),  # was a TypeError
    ],
)
def test_make_policy_arguments_of_the_wrong_kind(kw: dict, match: str) -> None:
    with pytest.raises(DaacInputError, match=match):
        make_policy(**kw)


def test_make_policy_shield_false_and_true_still_work() -> None:
    from daac.safety.policy import ShieldedPolicy

    assert not isinstance(make_policy("goal", shield=False), ShieldedPolicy)
    assert isinstance(make_policy("goal", shield=True), ShieldedPolicy)
    assert make_policy("fixed", lam=0.5).name == "fixed0.5"


# -- the per-robot contract: reset(num) and episode_start(mask) ------------------------------

POLICIES = [("daac", {"setup": "spin"}), ("dwa", {}), ("e2e", {}), ("daac", {"shield": True})]


@pytest.mark.parametrize(("name", "kw"), [*POLICIES, ("daac", {"planner": "astar"})])
@pytest.mark.parametrize("num", [-1, 2.5, "2", None])
def test_policy_reset_takes_a_robot_count(name: str, kw: dict, num: object) -> None:
    policy = make_policy(name, **kw)
    with pytest.raises(DaacInputError, match=r"^num: got"):  # was numpy's errors
        policy.reset(num)  # type: ignore[arg-type]


@pytest.mark.parametrize(("name", "kw"), [*POLICIES, ("daac", {"planner": "astar"})])
@pytest.mark.parametrize("mask", [np.array([2]), [0, 1, 0], np.ones((3, 1), bool)])
def test_episode_start_takes_a_boolean_mask(name: str, kw: dict, mask: object) -> None:
    """Slot indices cast to bool read as a mask: [2] made robot 0 forget (the planner),
    or nobody (the composed policy), without a word."""
    from daac.eval.policy import episode_start

    policy = make_policy(name, **kw)
    policy.reset(3)
    with pytest.raises(DaacInputError, match=r"^mask: got"):
        episode_start(policy, mask)  # type: ignore[arg-type]
    fn = getattr(policy, "episode_start", None)
    if fn is not None:  # called directly, as a wrapper calls its inner policy
        with pytest.raises(DaacInputError, match=r"^mask: got"):
            fn(mask)
    episode_start(policy, np.array([False, True, False]))  # a mask still works
    episode_start(policy, [True, False, True])


# -- a single env's episode that ended needs a reset -----------------------------------------


def _end_episode(env: object, action: int) -> None:
    while True:
        _, _, term, trunc, _ = env.step(action)  # type: ignore[attr-defined]
        if term or trunc:
            return


@pytest.mark.parametrize("kind", ["collision", "timeout"])
def test_step_after_the_episode_ended_needs_a_reset(kind: str) -> None:
    """It drove on through the wall at -10 a step, terminated every step, without a word."""
    import gymnasium as gym

    from daac.envs import GoalReachingEnv, ObstacleAvoidanceEnv

    env = ObstacleAvoidanceEnv() if kind == "collision" else GoalReachingEnv(max_episode_steps=3)
    env.reset(seed=0)
    _end_episode(env, 0 if kind == "collision" else 3)
    with pytest.raises(gym.error.ResetNeeded, match="after the episode ended"):
        env.step(0)
    with pytest.raises(DaacInputError, match=r"call env\.reset"):
        env.step(0)
    env.reset()
    env.step(0)  # a new episode steps again


@pytest.mark.parametrize("scenario", ["", 0, False])
@pytest.mark.parametrize("vector", [False, True])
def test_a_falsy_scenario_is_not_the_default_one(scenario: object, vector: bool) -> None:
    """Only None means the task's scenario; "" or 0 ran goal-training without a word."""
    from daac.envs import GoalReachingEnv, GoalReachingVectorEnv

    with pytest.raises(DaacInputError):
        if vector:
            GoalReachingVectorEnv(num_envs=2, scenario=scenario)  # type: ignore[arg-type]
        else:
            GoalReachingEnv(scenario=scenario)  # type: ignore[arg-type]
    assert GoalReachingEnv(scenario=None).scenario.name == "goal-training"


# -- the shield: its config's fields, and one robot's scan -----------------------------------


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"margin": "0.1"}, "margin"),  # was a TypeError from math.isfinite
        ({"margin": True}, "margin"),  # was 1 m
        ({"shadow": "inf"}, "shadow"),  # was a TypeError from a comparison
        ({"polyline": "no"}, "polyline"),  # truthy: turned the polyline on
        ({"nearest": 1}, "nearest"),
        ({"lead": float("nan")}, "lead"),
        ({"keep": 1.0}, "keep"),  # beyond the margin
    ],
)
def test_shield_config_fields(kw: dict, field: str) -> None:
    from daac.safety import ShieldConfig

    with pytest.raises(DaacInputError, match=rf"^shield\.{field}: got"):
        ShieldConfig(**kw)


def test_shield_config_rank_typo_names_the_rank() -> None:
    from daac.safety import ShieldConfig

    with pytest.raises(DaacInputError, match="did you mean 'fused'"):
        ShieldConfig(rank="fusd")


def test_the_shielded_policy_takes_one_robots_observation_as_the_composed_one_does() -> None:
    """NavigationEnv's observation ((108,), (2,)): the composed policy took it, and the
    same policy behind the shield was ValueError 'scan must be (N, 108), got (108,)'."""
    from daac.envs import NavigationEnv

    obs, _ = NavigationEnv().reset(seed=0)
    plain, shielded = make_policy("daac"), make_policy("daac", shield=True)
    plain.reset(1)
    shielded.reset(1)
    assert shielded.act(obs).shape == (1,)  # type: ignore[arg-type]
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    assert shielded.act(batch).tolist() == shielded.act(obs).tolist()  # type: ignore[arg-type]
    assert plain.act(obs).shape == (1,)  # type: ignore[arg-type]


# -- act on something that is not a Navigation observation ----------------------------------


@pytest.mark.parametrize("name", ["daac", "avoid", "e2e", "dwa"])
@pytest.mark.parametrize("shield", [False, True])
def test_act_on_what_is_not_an_observation_dict(name: str, shield: bool) -> None:
    policy = make_policy(name, shield=shield)
    policy.reset(1)
    scan = np.full((1, 108), 2.0)
    with pytest.raises(DaacInputError, match=r"^obs: got ndarray"):  # was numpy's IndexError
        policy.act(scan[0])  # type: ignore[arg-type]
    with pytest.raises(DaacInputError, match=r"^obs: has no 'goal' .*did you mean 'goals'"):
        policy.act({"scan": scan, "goals": np.ones((1, 2))})  # was a bare KeyError


# -- the navigation task has no one step cap: max_episode_steps was ignored -----------------


def test_navigation_max_episode_steps_is_refused_not_ignored() -> None:
    """NavigationEnv(max_episode_steps=10) ran 64 steps to a collision: the task caps each
    goal at the scenario's max_steps_per_goal, so the cap was dropped without a word."""
    from daac.envs import NavigationEnv, NavigationVectorEnv
    from daac.envs.config import TaskConfig
    from daac.eval.runner import run_episodes

    match = r"^max_episode_steps: got 10 for the navigation task"
    with pytest.raises(DaacInputError, match=match):
        NavigationEnv(max_episode_steps=10)
    with pytest.raises(DaacInputError, match=match):
        NavigationVectorEnv(num_envs=2, max_episode_steps=10)
    with pytest.raises(DaacInputError, match=match):
        run_episodes("three-goals", make_policy("goal"), task=TaskConfig(max_episode_steps=10))
    NavigationEnv(max_episode_steps=None).reset(seed=0)


def test_numpy_integers_are_numbers_to_task_config() -> None:
    from daac.envs.config import TaskConfig

    assert TaskConfig(c_reach=np.int64(1)).c_reach == 1  # was "got 1 (expected a number)"
    with pytest.raises(DaacInputError, match="c_reach"):
        TaskConfig(c_reach=np.bool_(True))  # type: ignore[arg-type]


# -- a user's skills (daac.compose.QModel) of the wrong shapes -------------------------------


class _Skill:
    """A QModel giving Q of ``qshape`` (default (N, a)) and V of ``vshape`` (default (N,))."""

    def __init__(self, a: int = 5, qshape: tuple = (), vshape: tuple = (), rows: int = 0) -> None:
        self.a, self.qshape, self.vshape, self.rows = a, qshape, vshape, rows

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.rows or len(obs)
        return np.zeros(self.qshape or (n, self.a)), np.zeros(self.vshape or (n,))


@pytest.mark.parametrize(
    ("goal", "avoid", "match"),
    [
        (_Skill(5), _Skill(8), "the goal skill has 5 actions, the avoid skill 8"),  # numpy's
        (_Skill(5), _Skill(qshape=(2,)), r"^avoid skill: q_and_v gave Q of shape \(2,\)"),
        (_Skill(rows=1), _Skill(), r"^goal skill: .*\(1, 5\).*for 2 observations"),  # was copied
        (_Skill(0), _Skill(0), r"^avoid skill: .*\(2, 0\)"),  # was argmax of an empty sequence
    ],
)
def test_skills_of_the_wrong_shapes(goal: _Skill, avoid: _Skill, match: str) -> None:
    from daac.compose import Composer, QDecomposition

    with pytest.raises(DaacInputError, match=match):
        Composer(goal, avoid, QDecomposition()).decide(GOOD_SCAN, GOOD_GOAL)


def test_a_skill_value_of_shape_n_1_is_read_as_n() -> None:
    from daac.compose import DAAC, Composer

    d = Composer(_Skill(), _Skill(vshape=(2, 1)), DAAC()).decide(GOOD_SCAN, GOOD_GOAL)
    assert d.v_o.shape == (2,) and d.action.shape == (2,)


# -- run_episodes' arguments of the wrong kind -----------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"policy": "daac"}, r"^policy: got str 'daac' .*make_policy\(name\)"),  # AttributeError
        ({"noise_std": "0.1"}, r"^noise_std: got '0\.1'"),  # float() read it
        ({"torch_threads": 0}, r"^torch_threads: got 0"),  # torch's RuntimeError
        ({"task": "paper"}, r"^task: got str"),  # an AttributeError
        ({"progress": 3}, r"^progress: got 3"),  # 'int' object is not callable, after a run
    ],
)
def test_run_episodes_arguments_of_the_wrong_kind(kw: dict, match: str) -> None:
    from daac.eval.runner import run_episodes

    args = {"policy": make_policy("goal"), **kw}
    with pytest.raises(DaacInputError, match=match):
        run_episodes("open-corner", args.pop("policy"), **args)


# -- Composer parts of the wrong kind -------------------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"rule": "daac"}, r"^rule: got str 'daac'"),  # an AttributeError at the first decision
        ({"goal": object()}, r"^goal: got object, which has no q_and_v"),
        ({"exclude": (-1,)}, r"^exclude: got \(-1,\)"),  # left out the last action
        ({"exclude": (0.5,)}, r"^exclude: got \(0\.5,\)"),  # left out action 0
        ({"exclude": 3}, r"^exclude: got 3"),  # 'int' object is not iterable
    ],
)
def test_composer_parts_of_the_wrong_kind(kw: dict, match: str) -> None:
    from daac.compose import Composer, QDecomposition

    args: dict = {"goal": _Skill(), "avoid": _Skill(), "rule": QDecomposition(), **kw}
    with pytest.raises(DaacInputError, match=match):
        Composer(args.pop("goal"), args.pop("avoid"), args.pop("rule"), **args)


@pytest.mark.parametrize("kw", [{"crash_range": 5.0}, {"crash_range": 2.0, "lidar_range": 1.5}])
def test_a_crash_range_beyond_the_lidar_is_refused(kw: dict) -> None:
    """No beam reads beyond range_max, so every episode ended as a crash on its first step."""
    from daac.envs import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv

    with pytest.raises(DaacInputError, match=r"^crash_range: .* beyond the lidar's range_max"):
        ObstacleAvoidanceEnv(**kw)
    with pytest.raises(DaacInputError, match=r"^crash_range: "):
        ObstacleAvoidanceVectorEnv(num_envs=2, **kw)
    ObstacleAvoidanceEnv(crash_range=0.5).reset(seed=0)  # fast_avoid's c_danger


def test_composed_policy_parts_of_the_wrong_kind() -> None:
    from daac.compose import Composer, QDecomposition
    from daac.eval.policy import ComposedPolicy

    with pytest.raises(DaacInputError, match=r"^composer: got str 'x'"):  # an AttributeError
        ComposedPolicy("x")  # type: ignore[arg-type]
    composer = Composer(_Skill(), _Skill(), QDecomposition())
    with pytest.raises(DaacInputError, match=r"^actions: malformed action set \[\[1\]\]"):
        ComposedPolicy(composer, actions=[[1]])  # type: ignore[arg-type]  # numpy's reshape
    assert ComposedPolicy(composer, actions=((0.4, 0), (0.0, 0.6))).actions == (
        (0.4, 0.0),
        (0.0, 0.6),
    )
