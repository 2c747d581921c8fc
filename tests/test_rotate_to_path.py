"""The planner's rotation shim (``PlannerConfig.rotate_*``): an in-place turn toward the
path, asked of the recovery shield, which checks it like any proposal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _policies import Seeker
from daac.errors import DaacInputError
from daac.eval.factory import make_policy
from daac.eval.planned import PlannedPolicy
from daac.eval.runner import run_episodes
from daac.planning import PlannerConfig
from daac.runtime.path import inside_turning_circle, keep_rotating, turning_radius
from daac.safety.policy import ShieldedPolicy
from daac.safety.recovery import RecoveryRank
from daac.sim.action_sets import ACTION_SETS, TABLE1
from daac.sim.builtin import load_scenario
from daac.sim.config import LidarConfig, RobotConfig
from test_shield import wall_scan

SPIN = RobotConfig(actions=ACTION_SETS["spin-stop"])  # Table 1, then stop, spin left, right
LEFT, RIGHT = 6, 7
TURN = 0.1 / 0.3  # Table 1's sharpest forward turn (a4, a5): 0.333 m


class Table1Seeker(Seeker):
    actions = TABLE1


def test_the_sharpest_forward_turn_and_its_circles() -> None:
    assert turning_radius(np.asarray(TABLE1)) == pytest.approx(TURN)
    assert turning_radius(np.array([[0.4, 0.0], [0.0, 0.6]])) == math.inf  # no arcs at all
    assert inside_turning_circle(0.0, 0.45, TURN)  # beside the robot, left
    assert inside_turning_circle(0.1, -0.5, TURN)  # and right
    assert not inside_turning_circle(0.0, 0.7, TURN)  # beyond the circle's far side
    assert not inside_turning_circle(0.5, 0.0, TURN)  # straight ahead: the robot drives to it
    assert not inside_turning_circle(0.0, 0.0, TURN)  # the robot's own place: on both circles


def test_one_rotation_rule_for_both_followers() -> None:
    kw = {"threshold": math.pi / 4, "inside_turn": True, "radius": TURN, "until": 0.12}

    def step(rotating: bool, new: bool, bearing: float, d: float = 2.0) -> bool:
        ahead, side = d * math.cos(bearing), d * math.sin(bearing)
        return keep_rotating(rotating, new, ahead, side, bearing, **kw)  # type: ignore[arg-type]

    assert step(False, True, 2.0) and not step(False, False, 2.0)  # only a new path starts it
    assert step(True, False, 0.5)  # under way: it lasts while the carrot is off the heading
    assert step(True, True, 0.5)  # a new path nearer the heading does not stop it
    assert not step(True, False, 0.1)  # within `until`: done
    assert step(False, False, math.pi / 2, d=0.45)  # beside the robot: inside the circle
    assert not keep_rotating(False, True, -2.0, 0.0, math.pi, **{**kw, "threshold": 0.0})


def test_the_request_names_the_shields_in_place_turn_on_that_side() -> None:
    rr = RecoveryRank(SPIN.action_array, 5)
    out = rr.requested(np.array([0, 3, 4]), np.array([0.0, 1.0, -1.0]))
    assert out.tolist() == [0, LEFT, RIGHT]
    with pytest.raises(ValueError, match="request"):
        rr.requested(np.array([0, 1]), np.array([1.0]))


class Asks(Table1Seeker):
    """The seeker, asking for the in-place turn ``side`` (+1 left) on every decision."""

    def __init__(self, side: float) -> None:
        super().__init__()
        self.side = side

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        acts = super().act(obs)
        self.last["spin_request"] = np.full(len(acts), self.side)
        return acts


def test_the_recovery_shield_runs_the_request_as_the_proposal_a_table1_robot_ignores_it() -> None:
    goal = np.array([[3.0, 0.0]])  # straight ahead: the seeker drives straight (0)
    pol = ShieldedPolicy(Asks(1.0), SPIN, LidarConfig())
    pol.reset(1)
    assert int(pol.act({"scan": wall_scan(3.0), "goal": goal})[0]) == LEFT
    assert not pol.last["override"][0] and int(pol.last["proposed"][0]) == LEFT
    # on a Table 1 robot (no in-place turns) the request is ignored: the seeker's pick runs
    plain = ShieldedPolicy(Asks(1.0), RobotConfig(actions=TABLE1), LidarConfig())
    plain.reset(1)
    assert int(plain.act({"scan": wall_scan(3.0), "goal": goal})[0]) == 0


BAD = [
    {"rotate_to_path": -0.1},
    {"rotate_until": 0.0},
    {"rotate_inside_turn": 1},
    {"rotate_to_path": math.nan},
    {"rotate_to_path": 4.0},
    {"rotate_to_path": True},
]


@pytest.mark.parametrize("bad", BAD)
def test_bad_rotation_constants_are_one_clear_error(bad: dict) -> None:
    field = next(iter(bad))
    with pytest.raises(DaacInputError, match=f"planner.{field}"):
        PlannerConfig(**bad)


def first_pose(scenario: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    ep = load_scenario(scenario).episode(0, np.random.default_rng(seed))
    return np.asarray(ep.start, dtype=np.float64), np.asarray(ep.goals[0], dtype=np.float64)


def planned_act(
    config: PlannerConfig, yaw: float, at: tuple[float, float] | None = None
) -> PlannedPolicy:
    """A planner in front of the seeker, one decision on turtlebot3-tour's first goal from
    its start (or ``at``) turned to ``yaw``."""
    sc = load_scenario("turtlebot3-tour")
    ep = sc.episode(0, np.random.default_rng(0))
    pol = PlannedPolicy(Table1Seeker(), config)
    pol.reset(1)
    pol.begin_episodes(np.array([0]), [ep])
    x, y = at if at is not None else (ep.start[0], ep.start[1])
    gx, gy = ep.goals[0]
    d = math.hypot(gx - x, gy - y)
    phi = math.atan2(gy - y, gx - x) - yaw
    pol.act({
        "pose": np.array([[x, y, yaw]]), "goal": np.array([[d, phi]], dtype=np.float32),
        "scan": np.full((1, 108), 3.5),
    })  # fmt: skip
    return pol


def test_a_new_path_behind_the_robot_asks_for_a_turn_toward_it_and_only_then() -> None:
    on = PlannerConfig()  # the default: Nav2's 45 degrees (session 23's rule)
    assert on.rotate_to_path == pytest.approx(math.pi / 4)
    start, goal = first_pose("turtlebot3-tour")
    toward = math.atan2(goal[1] - start[1], goal[0] - start[0])
    away = planned_act(on, toward + math.pi * 0.9)  # the path starts behind, to the left
    assert away.last["spin_request"].tolist() == [1.0]
    facing = planned_act(on, toward)
    assert facing.last["spin_request"].tolist() == [0.0]
    never = PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=False)
    off = planned_act(never, toward + math.pi * 0.9)
    assert off.last["spin_request"].tolist() == [0.0]
    assert away.params["planner_rotate_to_path"] == pytest.approx(math.pi / 4)


def test_a_goal_inside_the_turning_circle_asks_for_a_turn_toward_it() -> None:
    """A goal 0.45 m to the left, beside the heading: forward arcs of 0.33 m can only
    circle it. Only the inside-circle trigger asks (the path trigger is off here)."""
    _, goal = first_pose("turtlebot3-tour")
    beside = (float(goal[0]), float(goal[1]) - 0.45)  # the goal lies 0.45 m to the north
    inside = PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=True)
    assert planned_act(inside, 0.0, beside).last["spin_request"].tolist() == [1.0]
    assert PlannerConfig().rotate_inside_turn  # the default (session 23's rule 2)
    plain = PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=False)
    assert planned_act(plain, 0.0, beside).last["spin_request"].tolist() == [0.0]
    far = (float(goal[0]) - 1.5, float(goal[1]))  # 1.5 m straight ahead: reachable
    assert planned_act(inside, 0.0, far).last["spin_request"].tolist() == [0.0]


def test_daac_behind_the_planner_turns_in_place_to_the_path_and_the_bare_row_is_unchanged() -> None:
    """Behind the recovery shield the requested turns run (in-place turns at the start of
    a path facing away); without in-place turns the planner's actions are the ones it
    chose without the shim, decision for decision."""
    cfg = PlannerConfig(rotate_to_path=math.pi / 4, rotate_inside_turn=True)
    kw = {"episodes": 4, "seed": 7, "noise_std": 0.0, "record": True}
    spun = run_episodes(
        "bookstore",
        make_policy("daac", planner="astar", planner_config=cfg, shield=True,
                    shield_actions="spin-stop"),
        **kw,
    )  # fmt: skip
    acts = np.concatenate([r.trace["action"] for r in spun if r.trace is not None])
    asked = np.concatenate([r.trace.policy_data["spin_request"] for r in spun if r.trace])
    assert (asked != 0).any() and np.isin(acts[asked != 0], [LEFT, RIGHT]).mean() > 0.9
    bare = [
        make_policy("daac", planner="astar", planner_config=c)
        for c in (cfg, PlannerConfig(rotate_to_path=0.0, rotate_inside_turn=False))
    ]
    with_shim, without = (run_episodes("bookstore", p, **kw) for p in bare)
    for a, b in zip(with_shim, without, strict=True):
        assert a.trace is not None and b.trace is not None
        assert np.array_equal(a.trace["action"], b.trace["action"])
        assert a.outcome == b.outcome


def summary(success: float, collision: float, episodes: int = 100) -> dict:
    return {"success_rate": success, "collision_rate": collision, "episodes": episodes}


def test_the_rotation_rule_asks_one_point_no_more_collisions_and_no_set_two_below() -> None:
    from daac.eval.rotation_rule import ROTATION_RULE

    off = {"a": summary(0.95, 0.0), "b": summary(0.95, 0.0)}
    assert ROTATION_RULE.verdict(off, {"a": summary(0.97, 0.0), "b": summary(0.95, 0.0)})
    assert not ROTATION_RULE.verdict(off, {"a": summary(0.95, 0.0), "b": summary(0.96, 0.0)})
    assert not ROTATION_RULE.verdict(off, {"a": summary(0.99, 0.01), "b": summary(0.99, 0.0)})
    assert not ROTATION_RULE.verdict(off, {"a": summary(1.0, 0.0), "b": summary(0.92, 0.0)})


def test_the_rotation_script_runs_each_variant_and_names_the_pick(
    capsys: pytest.CaptureFixture,
) -> None:
    from _scripts import load_script

    load_script("rotation_rule").main(["path45", "--episodes", "1"])
    out = capsys.readouterr().out
    rows = [
        line for line in out.splitlines() if line.startswith("| off") or line.startswith("| path45")
    ]
    assert len(rows) == 2 and all(line.count("|") == 7 for line in rows)
    assert "verdict: path45" in out
    load_script("rotation_rule").main(["--second", "path45+inside", "--episodes", "1"])
    out = capsys.readouterr().out
    assert "seed 3200001" in out and "| path45 |" in out and "verdict: path45+inside" in out


def test_daac_eval_takes_the_rotation_threshold_and_refuses_it_without_the_planner() -> None:
    import subprocess
    import sys

    base = [sys.executable, "-m", "daac.cli", "eval", "bookstore", "--policy", "daac"]
    run = subprocess.run(
        [*base, "--episodes", "1", "--planner", "astar", "--planner-rotate-to-path", "0"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    bad = subprocess.run(
        [*base, "--planner-rotate-to-path", "0.5"], capture_output=True, text=True, check=False
    )
    assert bad.returncode != 0 and "--planner-rotate-to-path" in bad.stderr
    assert "Traceback" not in bad.stderr
    off = [*base, "--planner", "astar", "--episodes", "1", "--no-planner-rotate-inside-turn"]
    assert subprocess.run(off, capture_output=True, text=True, check=False).returncode == 0
    alone = subprocess.run(
        [*base, "--no-planner-rotate-inside-turn"], capture_output=True, text=True, check=False
    )
    assert alone.returncode != 0 and "--planner-rotate-inside-turn" in alone.stderr


def test_the_rules_variants_are_what_they_are_named_whatever_the_default() -> None:
    from daac.eval.rotation_rule import ROTATION_VARIANTS as V

    assert V["off"].rotate_to_path == 0.0 and not V["off"].rotate_inside_turn
    assert V["inside"].rotate_to_path == 0.0 and V["inside"].rotate_inside_turn
    assert V["path45"].rotate_to_path == pytest.approx(math.pi / 4)
    assert not V["path45"].rotate_inside_turn
    assert V["path90+inside"].rotate_to_path == pytest.approx(math.pi / 2)
