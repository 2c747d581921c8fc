"""Build any evaluated controller by name: daac, qd, goal, avoid, fixed, e2e, dwa.

The names, the composition setups and the bench rows live in the torch-free
:mod:`daac.eval.setups` (re-exported here).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from daac.agents.pretrained import load_weights
from daac.baselines.dwa import DWAPolicy
from daac.baselines.e2e import E2EPolicy
from daac.compose import DAAC, AvoidOnly, Composer, FixedLambda, GoalOnly, QDecomposition
from daac.compose.composer import TorchQModel
from daac.compose.rules import Rule
from daac.errors import DaacInputError, unknown_choice
from daac.eval.planned import with_planner
from daac.eval.policy import ComposedPolicy, Policy
from daac.eval.setups import (
    BENCH_ROWS,
    COMPOSED,
    DEFAULT_SETUP,
    POLICY_NAMES,
    SETUPS,
    Setup,
    setup_named,
)
from daac.safety import ShieldConfig
from daac.safety.policy import ShieldedPolicy
from daac.sim import constants as C
from daac.sim.action_sets import ACTION_SETS, action_table
from daac.sim.config import LidarConfig, RobotConfig

__all__ = [
    "BENCH_ROWS",
    "COMPOSED",
    "DEFAULT_SETUP",
    "POLICY_NAMES",
    "SETUPS",
    "Setup",
    "composition_rule",
    "make_policy",
    "policy_for_row",
    "setup_named",
]


def composition_rule(name: str, setup: Setup, *, lam: float = 1.0) -> Rule:
    """The rule behind a composed policy name."""
    rules: dict[str, Rule] = {
        "daac": DAAC(k_d=setup.k_d, c_t=setup.c_t, d_close=setup.d_close),
        "qd": QDecomposition(),
        "goal": GoalOnly(),
        "avoid": AvoidOnly(),
        "fixed": FixedLambda(lam, name=f"fixed{lam:g}"),
    }
    return rules[name]


def make_policy(
    name: str,
    *,
    weights_dir: str | Path | None = None,
    robot: RobotConfig | None = None,
    lidar: LidarConfig | None = None,
    setup: str | Setup = DEFAULT_SETUP,
    lam: float = 1.0,
    planner: str | None = None,
    shield: bool | ShieldConfig = False,
) -> Policy:
    """A Policy by name; composed ones load the goal and avoid weights (shipped by default).

    Args:
        name: one of POLICY_NAMES.
        weights_dir: a folder holding goal/, avoid/ (and e2e/) checkpoints;
            None uses the weights shipped in the package.
        robot / lidar: the robot DWA plans for (default: the paper's Turtlebot2).
        setup: the Avoidance network and DAAC constants of composed policies, by
            name (SETUPS) or as a Setup (``dataclasses.replace`` one to vary it).
        lam: the constant lambda of ``fixed``.
        shield: put the policy behind the safety shield (:mod:`daac.safety`;
            True = the default ShieldConfig) for ``robot`` and ``lidar``.
    """
    st = setup_named(setup) if isinstance(setup, str) else setup
    if robot is None and name in COMPOSED:  # the robot the setup's skills were trained for
        robot = RobotConfig(actions=action_table(st.action_set))
    robot = robot or RobotConfig()
    if shield is not False:
        inner = make_policy(
            name, weights_dir=weights_dir, robot=robot, lidar=lidar, setup=st, lam=lam,
            planner=planner,
        )  # fmt: skip
        config = shield if isinstance(shield, ShieldConfig) else None
        return ShieldedPolicy(inner, robot, lidar or LidarConfig(), config)
    if planner is not None:
        inner = make_policy(
            name, weights_dir=weights_dir, robot=robot, lidar=lidar, setup=st, lam=lam
        )
        return with_planner(inner, planner)
    if name not in POLICY_NAMES:
        raise unknown_choice("policy", name, POLICY_NAMES, field="--policy")
    if name == "dwa":
        return DWAPolicy(robot, lidar or LidarConfig())
    table = robot.action_array  # checkpoints must match it
    if name == "e2e":
        model, _ = load_weights("e2e", weights_dir, expect_actions=table)
        e2e = E2EPolicy(model)
        e2e.actions = robot.actions
        return e2e
    goal, _ = load_weights(st.goal_weights, weights_dir, expect_actions=table)
    avoid, meta = load_weights(st.avoid_weights, weights_dir, expect_actions=table)
    trained = float(meta.get("input", {}).get("scan", {}).get("range_max", C.LIDAR_RANGE_MAX))
    seen = C.LIDAR_RANGE_MAX if st.d_l is None else st.d_l
    if seen > trained + 1e-9:
        warnings.warn(
            f"the {st.avoid_weights} network was trained on scans of at most {trained:g} m but"
            f" will see up to {seen:g} m; clip them with d_l = {trained:g} (--d-l {trained:g})",
            stacklevel=2,
        )
    rule = composition_rule(name, st, lam=lam)
    composer = Composer(TorchQModel(goal), TorchQModel(avoid), rule, d_l=st.d_l)
    return ComposedPolicy(composer, name=rule.name, actions=robot.actions)


SHIELD_SUFFIX = "+shield"


def policy_for_row(row: str, weights_dir: str | Path | None = None) -> Policy:
    """The policy of a bench row: ``NAME`` (default setup) or ``NAME-SETUP`` for a composed one.

    ``ROW+planner`` puts the A* planner in front of it; a final ``+shield``
    (``daac+shield``, ``qd-paper+shield``) puts it behind the safety shield.
    """
    if row.endswith(SHIELD_SUFFIX) and len(row) > len(SHIELD_SUFFIX):
        inner = policy_for_row(row[: -len(SHIELD_SUFFIX)], weights_dir)
        shielded = ShieldedPolicy(inner)
        shielded.name = row
        return shielded
    base, plus, extra = row.partition("+")
    if plus and extra == "planner":
        return with_planner(policy_for_row(base, weights_dir), "astar")
    if plus:
        raise DaacInputError(
            f"unknown policy '{row}'", field="--policies", expected="ROW or ROW+planner"
        )
    name, _, setup = row.partition("-")
    if setup and not (name in COMPOSED or (name == "dwa" and setup in ACTION_SETS)):
        raise DaacInputError(
            f"unknown policy '{row}'",
            field="--policies",
            expected="a policy name, NAME-SETUP for a composed policy (e.g. daac-paper)"
            " or dwa-ACTIONSET (e.g. dwa-spin-stop)",
        )
    if name == "dwa" and setup:  # dwa-ACTIONSET: DWA over another action set (no networks)
        robot = RobotConfig(actions=action_table(setup, field=f"--policies {row}"))
        policy = make_policy(name, robot=robot)
        policy.name = row
        return policy
    if setup and setup not in SETUPS:
        raise unknown_choice("setup", setup, SETUPS, field=f"--policies {row}")
    policy = make_policy(name, weights_dir=weights_dir, setup=setup or DEFAULT_SETUP)
    if setup:
        policy.name = row
    return policy
