"""The robot a sweep's evaluation drives and the shipped networks a composed policy adds.

The eval scenarios (built-in and files) all give the Table 1 robot, so a trial trained on
another action set (the ``*_spin*`` presets: ``spin-stop``) could not be evaluated: its
network picks actions the scenario's robot does not have. Instead, the evaluation drives
the scenario's robot with the trained network's own action table (from its model.json).
A composed policy runs the trial's network beside a shipped network of the other skill,
which must be one trained on the same set, with the constants chosen for that set:
``EVAL_SETS`` says which, per action set. A table of no known set can still be evaluated
by the trained network alone; a composed policy on it is refused (``eval.policy``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from daac.errors import DaacInputError
from daac.sim.action_sets import action_set_name


@dataclass(frozen=True)
class EvalSet:
    """What a composed sweep evaluation uses on one action set."""

    setup: str
    """``daac.eval.setups.SETUPS`` name whose eq. (16)-(18) constants the policy uses."""
    shipped: dict[str, str]
    """Skill -> the shipped network run beside a trial of the other skill."""


EVAL_SETS: dict[str, EvalSet] = {
    # what sweeps used before action sets: seek's constants, the shipped goal and avoid nets
    "table1": EvalSet("seek", {"goal": "goal", "avoid": "avoid"}),
    # the spin setup's skills and constants (stop left out of eq. 17, in-place turns held)
    "spin-stop": EvalSet("spin", {"goal": "goal-spin", "avoid": "avoid-spin"}),
}


def eval_set(actions: Any, policy: str, beside: bool, file: str | None) -> EvalSet:
    """The :class:`EvalSet` of the trained network's action table ``actions``.

    Args:
        beside: whether ``policy`` runs a shipped network beside the trial's.

    Raises:
        DaacInputError: ``policy`` needs a shipped network, and none was trained on
            ``actions`` (``eval.policy``).
    """
    name = action_set_name(np.asarray(actions, dtype=np.float64).reshape(-1, 2).tolist())
    if name in EVAL_SETS:
        return EVAL_SETS[name]
    if beside:
        raise DaacInputError(
            f"policy '{policy}' runs a shipped network beside the trained one, and no shipped"
            f" network drives the trained action set {np.asarray(actions).tolist()}",
            file=file,
            field="eval.policy",
            expected="the trained skill's own policy, or an action set of " + " | ".join(EVAL_SETS),
        )
    return EVAL_SETS["table1"]  # its setup is not used: the policy runs the network alone


def with_actions(robot: Any, actions: Any) -> Any:
    """``robot`` (a RobotConfig) driving the (K, 2) table ``actions`` instead of its own."""
    table = tuple((float(v), float(w)) for v, w in np.asarray(actions, dtype=np.float64))
    return dataclasses.replace(robot, actions=table)
