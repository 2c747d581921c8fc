"""model.json records the robot a network learned on (session 22): the radius and decision
period go into an export, a robot unlike it is warned about, a damaged record refused."""

from __future__ import annotations

import dataclasses
import json
import shutil
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest

from daac.agents.checkpoint import MODEL_META, load_checkpoint
from daac.agents.pretrained import SHIPPED, SHIPPED_ROBOT, weights_path
from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import make_policy
from daac.eval.setups import setup_named
from daac.sim.builtin import load_scenario
from daac.sim.config import RobotConfig


def _copy(tmp_path: Path, name: str, robot: dict[str, Any] | None) -> Path:
    """A copy of the shipped network ``name`` whose model.json records ``robot``."""
    dst = tmp_path / name
    shutil.copytree(weights_path(name), dst)
    meta = json.loads((dst / MODEL_META).read_text())
    meta["input"]["robot"] = robot
    (dst / MODEL_META).write_text(json.dumps(meta))
    return dst


@pytest.mark.parametrize("env_id", [GOAL_ENV_ID, AVOID_ENV_ID])
def test_an_envs_inputs_name_its_robot(env_id: str) -> None:
    """What a training run writes into model.json's ``input``: the scenario's robot."""
    sc = load_scenario("cluttered-dense")
    big = dataclasses.replace(sc, robot=RobotConfig(radius=0.25, dt=0.1))
    env = gym.make(env_id, scenario=big)
    try:
        robot = env.unwrapped.input_spec()["robot"]
    finally:
        env.close()
    assert (robot["radius"], robot["dt"]) == (0.25, 0.1)


@pytest.mark.parametrize(
    ("robot", "field"),
    [
        ({"radius": -0.1, "dt": 0.2}, "input.robot.radius"),
        ({"radius": 0.177, "dt": "fast"}, "input.robot.dt"),
        ([0.177, 0.2], "input.robot"),
    ],
)
def test_a_damaged_robot_record_is_one_error_naming_model_json(
    tmp_path: Path, robot: Any, field: str
) -> None:
    d = _copy(tmp_path, "goal", robot)
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(d)
    assert str(e.value).startswith(f"{d / MODEL_META}: {field}")


def _warnings(policy: str = "daac", **kwargs: Any) -> list[str]:
    """The robot warnings ``make_policy(policy, setup="seek", ...)`` gives."""
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        make_policy(policy, setup="seek", **kwargs)
    return [str(w.message) for w in got if "network will drive" in str(w.message)]


def test_a_robot_unlike_the_trained_one_is_warned_about_once_per_network(
    tmp_path: Path,
) -> None:
    trained = {"radius": 0.177, "dt": 0.2}
    goal, avoid = _copy(tmp_path, "goal", trained), _copy(tmp_path, "avoid-seek", trained)
    nets = {"goal_weights": str(goal), "avoid_weights": str(avoid)}
    assert _warnings(robot=RobotConfig(), **nets) == []  # the same robot
    assert _warnings(robot=RobotConfig(radius=0.105), **nets) == []  # a smaller disc
    wide = _warnings(robot=RobotConfig(radius=0.25), **nets)
    assert wide == [
        f"the {ref} network will drive a 0.25 m robot (trained: 0.177 m); its decisions may be poor"
        for ref in (goal, avoid)
    ]
    slow = _warnings(robot=RobotConfig(dt=0.1), avoid_weights=str(avoid))
    assert slow == [
        f"the {ref} network will drive decisions every 0.1 s (trained: 0.2 s); its"
        " decisions may be poor"
        for ref in ("goal", avoid)
    ]  # the shipped goal network records none: it learned on SHIPPED_ROBOT


def test_a_shipped_network_is_compared_with_the_robot_it_learned_on() -> None:
    """The shipped networks record no robot; they learned on SHIPPED_ROBOT (the next test
    checks it), so a larger robot is warned about for them too."""
    assert _warnings(robot=RobotConfig()) == []
    wide = _warnings(robot=RobotConfig(radius=0.3))
    assert wide == [
        f"the {ref} network will drive a 0.3 m robot (trained: 0.177 m); its decisions may be poor"
        for ref in ("goal", "avoid-seek")
    ]


def test_every_shipped_network_learned_on_the_shipped_robot() -> None:
    """SHIPPED_ROBOT is what each shipped model.json's own training env (its config's
    env_id and env_kwargs, ensemble members included) states as its robot today."""
    seen: dict[str, dict[str, Any]] = {}
    for name in SHIPPED:
        for path in sorted(weights_path(name).rglob(MODEL_META)):
            config = json.loads(path.read_text())["config"]
            key = json.dumps([config["env_id"], config.get("env_kwargs") or {}], sort_keys=True)
            if key not in seen:
                env = gym.make(config["env_id"], **(config.get("env_kwargs") or {}))
                try:
                    seen[key] = env.unwrapped.input_spec()["robot"]
                finally:
                    env.close()
            assert {k: seen[key][k] for k in SHIPPED_ROBOT} == SHIPPED_ROBOT, path
    assert len(seen) >= 8  # the Fig. 5 room, cluttered-dense, partner-crops, spin-stop, ...


def test_an_export_carries_the_trained_robot_and_refuses_two(tmp_path: Path) -> None:
    setup = setup_named("seek")
    goal = _copy(tmp_path, "goal", {"radius": 0.2, "dt": 0.25})
    out = export_navigator(tmp_path / "nav", setup, goal_weights=str(goal), onnx=False)
    meta = json.loads((out / "navigator.json").read_text())
    assert (meta["dt"], meta["task"]["robot_radius"]) == (0.25, 0.2)
    plain = export_navigator(tmp_path / "plain", setup, onnx=False)  # no record: Turtlebot2
    meta = json.loads((plain / "navigator.json").read_text())
    assert (meta["dt"], meta["task"]["robot_radius"]) == (0.2, 0.177)
    avoid = _copy(tmp_path, "avoid-seek", {"radius": 0.2, "dt": 0.2})
    with pytest.raises(DaacInputError, match=r"input\.robot\.dt") as e:
        export_navigator(
            tmp_path / "two", setup, goal_weights=str(goal), avoid_weights=str(avoid), onnx=False
        )
    assert str(goal) in str(e.value) and str(avoid) in str(e.value)
    assert not (tmp_path / "two").exists()


def test_daac_eval_warns_for_a_scenario_robot_larger_than_the_networks(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """What a CLI user sees: one line a network, the run goes on."""
    from daac.sim.builtin import SCENARIO_DIR
    from test_inputs_cli import in_process

    text = (SCENARIO_DIR / "open-corner.yaml").read_text()
    big = tmp_path / "big.yaml"
    big.write_text(text + "robot: {radius: 0.25}\n")
    args = ("--policy", "daac", "--setup", "seek", "--episodes", "1")
    res = in_process(capsys, "eval", str(big), *args)
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip().splitlines() == [
        f"daac: warning: the {ref} network will drive a 0.25 m robot (trained: 0.177 m);"
        " its decisions may be poor"
        for ref in ("goal", "avoid-seek")
    ]


def test_ensemble_members_of_two_robots_are_refused_and_one_record_stands_for_all(
    tmp_path: Path,
) -> None:
    """Members without the record (the shipped ones) combine with one that has it, whose
    robot the ensemble then states; two records that differ are one error."""
    from daac.agents.ensemble_write import write_ensemble

    plain = weights_path("avoid-seek")
    small = _copy(tmp_path, "avoid-robust", {"radius": 0.12, "dt": 0.2})
    ens = write_ensemble(tmp_path / "ens", [plain, small], "avoid")
    _, meta = load_checkpoint(ens, expect_kind="avoid")
    assert meta["input"]["robot"] == {"radius": 0.12, "dt": 0.2}
    assert _warnings("avoid", avoid_weights=str(ens)) == [
        f"the {ens} network will drive a 0.177 m robot (trained: 0.12 m); its decisions may be poor"
    ]
    other = _copy(tmp_path, "avoid-seek", {"radius": 0.12, "dt": 0.1})
    with pytest.raises(DaacInputError) as e:
        write_ensemble(tmp_path / "two", [small, other], "avoid")
    assert "input.robot.dt" in str(e.value) and "0.1 here, 0.2 in member" in str(e.value)
