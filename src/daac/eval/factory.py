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
from daac.sim import constants as C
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
        planner: ``"astar"`` puts the global planner of map worlds in front of
            the policy (:class:`~daac.eval.planned.PlannedPolicy`); None: mapless.
    """
    if planner is not None:
        inner = make_policy(
            name, weights_dir=weights_dir, robot=robot, lidar=lidar, setup=setup, lam=lam
        )
        return with_planner(inner, planner)
    if name not in POLICY_NAMES:
        raise unknown_choice("policy", name, POLICY_NAMES, field="--policy")
    if name == "dwa":
        return DWAPolicy(robot or RobotConfig(), lidar or LidarConfig())
    if name == "e2e":
        model, _ = load_weights("e2e", weights_dir)
        return E2EPolicy(model)
    st = setup_named(setup) if isinstance(setup, str) else setup
    goal, _ = load_weights("goal", weights_dir)
    avoid, meta = load_weights(st.avoid_weights, weights_dir)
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
    return ComposedPolicy(composer, name=rule.name)


def policy_for_row(row: str, weights_dir: str | Path | None = None) -> Policy:
    """The policy of a bench row: ``NAME`` (default setup) or ``NAME-SETUP`` for a composed
    one, either followed by ``+planner`` for the A* planner in front of it."""
    base, plus, extra = row.partition("+")
    if plus and extra == "planner":
        return with_planner(policy_for_row(base, weights_dir), "astar")
    if plus:
        raise DaacInputError(
            f"unknown policy '{row}'", field="--policies", expected="ROW or ROW+planner"
        )
    name, _, setup = row.partition("-")
    if setup and name not in COMPOSED:
        raise DaacInputError(
            f"unknown policy '{row}'",
            field="--policies",
            expected="a policy name, or NAME-SETUP for a composed policy (e.g. daac-paper)",
        )
    if setup and setup not in SETUPS:
        raise unknown_choice("setup", setup, SETUPS, field=f"--policies {row}")
    policy = make_policy(name, weights_dir=weights_dir, setup=setup or DEFAULT_SETUP)
    if setup:
        policy.name = row
    return policy
