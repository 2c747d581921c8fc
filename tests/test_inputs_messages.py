"""Review 18, item 10: each bad input is one error naming the file, the full field path and
what was expected, in the package's words (never pydantic's).

Config files' ``env_kwargs`` and ``network``, the PQN preset's wrong types, a config's
unknown ``env_id``, a scenario whose lidar the network cannot take, bench's ``--policies``.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from daac.errors import DaacInputError
from test_inputs_cli import in_process, one_line_error


def error_line(res: subprocess.CompletedProcess[str]) -> str:
    """The one ``daac: error:`` line of a refused command (exit 2), without its prefix."""
    return one_line_error(res).removeprefix("daac: error: ")


BUDGET = {"fast_goal": ("--episodes", "1"), "pqn_goal": ("--set", "max_env_steps=1")}


def train(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str, *args: str
) -> subprocess.CompletedProcess[str]:
    """``daac train goal --preset PRESET ARGS`` into a fresh run folder (a refused start)."""
    run_dir = tmp_path / "run"
    base = ("train", "goal", "--preset", preset, "--run-dir", str(run_dir), *BUDGET[preset])
    res = in_process(capsys, *base, *args, "--quiet", "--no-plot")
    assert not run_dir.exists()  # refused before the run folder is made
    return res


# -- the PQN trainer's config errors are the DQN one's ---------------------------------


@pytest.mark.parametrize("preset", ["fast_goal", "pqn_goal"])
def test_a_learning_rate_that_is_no_number_says_a_number(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str
) -> None:
    res = train(capsys, tmp_path, preset, "--set", "learning_rate=abc")
    assert error_line(res) == "learning_rate: wrong type str (expected a number)"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"learning_rate": "abc"}, "c.yaml: learning_rate: wrong type str (expected a number)"),
        ({"num_envs": 1.5}, "c.yaml: num_envs: wrong type float (expected a whole number)"),
        ({"loss": "hubr"}, "c.yaml: loss: invalid value 'hubr' (expected huber | mse);"),
        (
            {"bar": {"min_success": "x"}},
            "c.yaml: bar.min_success: wrong type str (expected a number or null)",
        ),
        (
            {"bar": 3},
            "c.yaml: bar: wrong type int (expected a mapping with keys min_success,",
        ),
        (
            {"bar": {"min_sucess": 1}},
            "c.yaml: bar.min_sucess: unknown key 'min_sucess' (expected one of min_success,",
        ),
        ({"minibatches": 3}, "c.yaml: num_envs x rollout_steps must divide into minibatches"),
    ],
)
def test_pqn_config_errors_are_in_the_package_s_words(data: dict, message: str) -> None:
    from daac.agents.pqn_config import pqn_config_from_dict

    with pytest.raises(DaacInputError) as err:
        pqn_config_from_dict(data, base="pqn_goal", file="c.yaml")
    text = str(err.value)
    assert text.startswith(message), text
    for pydantic_words in ("Input should", "Value error", "Field required", "<class"):
        assert pydantic_words not in text


# -- a config's env_id that is not the skill's ----------------------------------------


@pytest.mark.parametrize("preset", ["fast_goal", "pqn_goal"])
def test_an_unknown_env_id_in_a_config_names_the_file_and_field(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str
) -> None:
    cfg = tmp_path / "envid.yaml"
    cfg.write_text("env_id: Foo-v0\n")
    res = train(capsys, tmp_path, preset, "--config", str(cfg))
    assert error_line(res) == (
        f"{cfg}: env_id: unknown env 'Foo-v0' (expected daac/GoalReaching-v0 for the goal skill)"
    )


def test_an_env_id_of_another_skill_or_a_misspelt_one_says_so() -> None:
    from daac.agents.launch import build_config

    other = {"env_id": "daac/ObstacleAvoidance-v0", "network": {"kind": "avoid"}}
    with pytest.raises(DaacInputError) as err:
        build_config("goal", "fast_goal", other, file="c.yaml", given=set(other))
    assert str(err.value) == (
        "c.yaml: env_id: daac/ObstacleAvoidance-v0 is the avoid skill's env, not the goal"
        " skill's (expected daac/GoalReaching-v0 for the goal skill)"
    )
    typo = {"env_id": "daac/GoalReachin-v0"}
    with pytest.raises(DaacInputError, match=r"^env_id: unknown env .*'daac/GoalReaching-v0'\?$"):
        build_config("goal", "pqn_goal", typo, given=set(typo))
    gym = {"env_id": "CartPole-v1", "network": {"kind": "goal"}}
    with pytest.raises(DaacInputError, match=r"^env_id: CartPole-v1 is not the env of a daac"):
        build_config("goal", "fast_goal", gym, given=set(gym))
    # the env of a resumed run (not written by the user) still blames the run
    with pytest.raises(DaacInputError, match=r"^preset: the run in r trains daac/Obstacle"):
        build_config("goal", "fast_goal", other, origin="the run in r", given=())


def test_an_env_id_alone_is_named_before_the_network_is_checked_on_it() -> None:
    """Without a network of that env beside it, the preset's network kind used to be the
    error (``network.kind: invalid value 'goal' (expected 'avoid' | 'mlp' ...)``)."""
    from daac.agents.launch import build_config

    other = {"env_id": "daac/ObstacleAvoidance-v0"}
    with pytest.raises(DaacInputError, match=r"^env_id: daac/ObstacleAvoidance-v0 is the avoid"):
        build_config("goal", "fast_goal", other, given=set(other))


@pytest.mark.parametrize(
    ("doc", "head"),
    [
        ({"set": {"env_id": "daac/ObstacleAvoidance-v0"}}, "s.yaml: set.env_id: daac/Obstacle"),
        ({"set": {"env_id": "daac/GoalReachin-v0"}}, "s.yaml: set.env_id: unknown env"),
        ({"grid": {"env_id": ["daac/GoalReaching-v0", "Nope-v0"]}}, "s.yaml: grid.env_id[1]: "),
    ],
)
def test_a_sweep_s_env_id_is_its_key_not_the_preset(doc: dict, head: str) -> None:
    """It used to read ``preset: preset 'fast_goal' trains daac/GoalReachin-v0``."""
    from daac.sweep.spec import parse_spec

    with pytest.raises(DaacInputError) as err:
        parse_spec({"skill": "goal", "preset": "fast_goal", **doc}, "s.yaml")
    assert str(err.value).startswith(head), str(err.value)
    assert "expected daac/GoalReaching-v0 for the goal skill" in str(err.value)


# -- env_kwargs and network entries of a --config file ---------------------------------

ENV_NETWORK = [
    (
        "env_kwargs: {scenario: nope}",
        "env_kwargs.scenario: unknown scenario 'nope' (expected a YAML path or one of ",
    ),
    ("env_kwargs: {noise_std: -1}", "env_kwargs.noise_std: got -1 (expected >= 0 m)"),
    (
        "env_kwargs: {scenari: foo}",
        "env_kwargs.scenari: unknown option 'scenari' (expected one of scenario, ",
    ),
    # the env compares them with numbers unchecked: a bare TypeError ("refused by the env")
    ("env_kwargs: {noise_std: abc}", "env_kwargs.noise_std: got 'abc' (expected a number >= 0 m)"),
    ("env_kwargs: {noise_std: nan}", "env_kwargs.noise_std: got 'nan' (expected a number >= 0 m)"),
    ("env_kwargs: {lidar_range: nan}", "env_kwargs.lidar_range: got 'nan' (expected a number of"),
    ("env_kwargs: {noise_std: true}", "env_kwargs.noise_std: got True (expected a number >= 0 m)"),
    ("network: {kind: goal, hiden: 64}", "network.hiden: unknown key 'hiden' for a 'goal' network"),
    (
        "network: {kind: goal, shared: [0]}",
        "network.shared[0]: 0 is out of range (expected a size in 1..4096)",
    ),
]


@pytest.mark.parametrize("preset", ["fast_goal", "pqn_goal"])
@pytest.mark.parametrize(("doc", "message"), ENV_NETWORK, ids=[m[:22] for _, m in ENV_NETWORK])
def test_env_kwargs_and_network_errors_name_the_file_and_the_key(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str, doc: str, message: str
) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(doc + "\n")
    line = error_line(train(capsys, tmp_path, preset, "--config", str(cfg)))
    assert line.startswith(f"{cfg}: {message}"), line


def test_env_kwargs_errors_without_a_config_file_still_name_the_key(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    line = error_line(train(capsys, tmp_path, "fast_goal", "--set", "env_kwargs.scenari=x"))
    assert line.startswith("env_kwargs.scenari: unknown option 'scenari'"), line
    assert line.endswith("did you mean 'scenario'?"), line


@pytest.mark.parametrize("key", ["noise_std", "lidar_range"])
def test_a_lidar_option_of_text_is_named_as_c_p_is(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, key: str
) -> None:
    """``--set env_kwargs.noise_std=nan`` (YAML's ``nan`` is text) used to read
    ``env_kwargs: refused by the env: '>=' not supported between instances of 'str' and 'int'``;
    ``env_kwargs.c_p=nan`` already read ``env_kwargs.c_p: got 'nan' (expected a number)``."""
    line = error_line(train(capsys, tmp_path, "fast_goal", "--set", f"env_kwargs.{key}=nan"))
    assert line.startswith(f"env_kwargs.{key}: got 'nan' (expected a number "), line
    from daac.sweep.spec import parse_spec

    with pytest.raises(DaacInputError) as err:
        parse_spec({"skill": "avoid", "set": {"env_kwargs": {key: "nan"}}}, "s.yaml")
    assert str(err.value).startswith(f"s.yaml: set.env_kwargs.{key}: got 'nan' (expected"), err


def test_a_scenario_file_of_env_kwargs_keeps_its_own_file_and_field(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    scen = tmp_path / "s.yaml"
    scen.write_text("name: t\nepisodes:\n  - start: [1, 1, 1e9]\n    goals: [[4, 4]]\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"env_kwargs: {{scenario: '{scen}'}}\n")
    line = error_line(train(capsys, tmp_path, "fast_goal", "--config", str(cfg)))
    assert line.startswith(f"{scen}: episodes[0].start[2]: "), line


def test_every_preset_passes_the_pre_training_build() -> None:
    """The check before a run folder builds what each shipped preset trains, without a word."""
    from daac.agents.launch import SKILL_ENVS, build_config, check_buildable, skill_presets

    for skill in SKILL_ENVS:
        for preset in skill_presets(skill):
            check_buildable(build_config(skill, preset, {}))


# -- a scenario file whose lidar the Avoidance network cannot take ----------------------


def test_a_lidar_beam_mismatch_names_the_scenario_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    scen = tmp_path / "lid50.yaml"
    scen.write_text(
        "name: t\nworld: {bounds: [0, 0, 5, 5]}\n"
        "episodes:\n  - start: [1, 1, 0]\n    goals: [[4, 4]]\n"
        "max_steps_per_goal: 50\nlidar: {beams: 50}\n"
    )
    line = error_line(in_process(capsys, "eval", str(scen), "--policy", "daac"))
    assert line.startswith(f"{scen}: lidar.beams: the scenario's lidar has 50 beams but "), line


# -- daac bench --policies and --shield-actions ----------------------------------------


@pytest.mark.parametrize(
    ("row", "message", "near"),
    [
        ("daak", "--policies: unknown policy 'daak' (expected daac | qd | goal |", "daac"),
        ("daak-paper", "--policies: unknown policy 'daak' (", "daac"),
        ("daak+planner", "--policies: unknown policy 'daak' (", "daac"),
        ("dwa+planer", "--policies: unknown policy 'dwa+planer' (expected ROW,", "dwa+planner"),
        ("daac+sheild", "--policies: unknown policy 'daac+sheild' (", "daac+shield"),
    ],
)
def test_a_bench_row_names_policies_with_a_did_you_mean(row: str, message: str, near: str) -> None:
    from daac.eval.factory import policy_for_row

    with pytest.raises(DaacInputError) as err:
        policy_for_row(row)
    text = str(err.value)
    assert text.startswith(message), text
    assert text.endswith(f"; did you mean '{near}'?"), text


def test_bench_shield_actions_is_named_as_written(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ("bench", "--policies", "dwa", "--shield", "--shield-actions", "spin-stp")
    line = error_line(in_process(capsys, *args, "--out", str(tmp_path / "b")))
    assert line == (
        "--shield-actions: unknown action set 'spin-stp' (expected table1 | spin-stop);"
        " did you mean 'spin-stop'?"
    )
    assert not (tmp_path / "b").exists()


def test_eval_shield_actions_has_a_did_you_mean(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A near miss is named; 'bogus' is near nothing, so only the sets are listed."""
    base = ("eval", "open-corner", "--policy", "daac", "--shield", "--shield-actions")
    line = error_line(in_process(capsys, *base, "spin-stp"))
    assert line.endswith("(expected table1 | spin-stop); did you mean 'spin-stop'?"), line
    line = error_line(in_process(capsys, *base, "bogus"))
    assert line == "--shield-actions: unknown action set 'bogus' (expected table1 | spin-stop)"
