"""Run-time composition of trained skills (pure: no training, no optimiser)."""

from daac.compose.composer import Composer, Decision, QModel, TorchQModel
from daac.compose.rules import (
    DAAC,
    AvoidOnly,
    FixedLambda,
    GoalOnly,
    QDecomposition,
    Rule,
    daac_lambda,
)

__all__ = [
    "DAAC",
    "AvoidOnly",
    "Composer",
    "Decision",
    "FixedLambda",
    "GoalOnly",
    "QDecomposition",
    "QModel",
    "Rule",
    "TorchQModel",
    "daac_lambda",
]
