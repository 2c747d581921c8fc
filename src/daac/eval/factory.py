"""Build any evaluated controller by name: daac, qd, goal, avoid, fixed, e2e, dwa."""

from __future__ import annotations

from pathlib import Path

from daac.agents.pretrained import load_weights
from daac.baselines.dwa import DWAPolicy
from daac.baselines.e2e import E2EPolicy
from daac.compose import DAAC, AvoidOnly, Composer, FixedLambda, GoalOnly, QDecomposition
from daac.compose.composer import TorchQModel
from daac.compose.rules import D_G_DEFAULT, Rule
from daac.errors import DaacInputError, did_you_mean
from daac.eval.policy import ComposedPolicy, Policy
from daac.sim import constants as C
from daac.sim.config import LidarConfig, RobotConfig

POLICY_NAMES = ("daac", "qd", "goal", "avoid", "fixed", "e2e", "dwa")


def composition_rule(name: str, *, d_close: float = D_G_DEFAULT, lam: float = 1.0) -> Rule:
    """The rule behind a composed policy name."""
    rules: dict[str, Rule] = {
        "daac": DAAC(d_close=d_close),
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
    d_close: float | None = None,
    lam: float = 1.0,
    d_l: float | None = C.D_L,
    avoid_weights: str = "avoid-margin",
) -> Policy:
    """A Policy by name; composed ones load the goal and avoid weights (shipped by default).

    Args:
        name: one of POLICY_NAMES.
        weights_dir: a folder holding goal/, avoid/ (and e2e/) checkpoints;
            None uses the weights shipped in the package.
        robot / lidar: the robot DWA plans for (default: the paper's Turtlebot2).
        d_close: D_g of eq. (15) for ``daac``, metres (None: ``D_G_DEFAULT``).
        lam: the constant lambda of ``fixed``.
        d_l: eq. (18) clip of the scan the Avoidance network sees, metres; None
            feeds the raw scan (what the network was trained on).
        avoid_weights: which shipped avoidance network composed policies use:
            "avoid-margin" (trained with the c_danger crash margin; composes far
            better) or "avoid" (trained on touching-only crashes; the better
            skill alone). See docs/TRAINING.md.
    """
    if name not in POLICY_NAMES:
        raise DaacInputError(
            f"unknown policy '{name}'",
            field="--policy",
            expected=" | ".join(POLICY_NAMES),
            hint=did_you_mean(name, POLICY_NAMES),
        )
    if name == "dwa":
        return DWAPolicy(robot or RobotConfig(), lidar or LidarConfig())
    if name == "e2e":
        model, _ = load_weights("e2e", weights_dir)
        return E2EPolicy(model)
    goal, _ = load_weights("goal", weights_dir)
    avoid, _ = load_weights(avoid_weights, weights_dir)
    rule = composition_rule(name, d_close=D_G_DEFAULT if d_close is None else d_close, lam=lam)
    composer = Composer(TorchQModel(goal), TorchQModel(avoid), rule, d_l=d_l)
    return ComposedPolicy(composer, name=rule.name)
