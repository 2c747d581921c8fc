"""Composition rules: how much each skill's Q-values count in a decision.

A rule maps the Avoidance network's value ``V_o`` and the goal distance
``d_g`` to a pair of weights ``(w_g, w_o)``; the fused Q-values are
``w_g * Q_g + w_o * Q_o`` and the action their argmax (eq. 17).

* DAAC (eqs. 14-16): ``w_g = 1``, ``w_o = lambda = 0`` if ``d_g <= D_g``
  else ``exp(-k_D (V_o - c_T))``.
* Q-decomposition (eq. 13 with ``w_i = 1``): ``(1, 1)``.
* goal-only ``(1, 0)``, avoid-only ``(0, 1)``, fixed lambda ``(1, c)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from daac.errors import DaacInputError
from daac.runtime.inputs import finite_number
from daac.sim import constants as C

# Exponent bound of eq. (16): exp(60) ~ 1e26 is already "only avoidance counts",
# and keeps lambda finite (and Q_DAAC free of inf/NaN) whatever V_o is.
MAX_EXPONENT: float = 60.0
D_G_DEFAULT: float = C.D_G  # metres; paper setup, benchmarks/ablate_compose.py (paper: none)


def _check(
    name: str,
    value: object,
    expected: str,
    *,
    lo: float | None = None,
    lo_open: float | None = None,
) -> None:
    """A finite real ``value`` (>= lo, or > lo_open), else a DaacInputError naming ``name``."""
    if not finite_number(value, lo=lo, lo_open=lo_open):
        raise DaacInputError(f"got {value!r}", field=name, expected=expected)


class Rule(Protocol):
    """Weights of the two skills for a batch of states."""

    @property
    def name(self) -> str:
        """Short name of the rule (a class constant or a field)."""
        ...

    def weights(self, v_o: np.ndarray, d_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(w_g, w_o), each of shape (N,), for V_o (N,) and goal distances d_g (N,) in metres."""
        ...


def daac_lambda(
    v_o: np.ndarray, d_g: np.ndarray, k_d: float, c_t: float, d_close: float
) -> np.ndarray:
    """Eqs. (15)-(16): 0 within ``d_close`` (D_g) of the goal, else exp(-k_D (V_o - c_T)).

    The exponent is clipped to [-MAX_EXPONENT, MAX_EXPONENT]; a NaN V_o counts
    as the most dangerous value (lambda at its bound), never as NaN.
    """
    expo = -k_d * (np.asarray(v_o, dtype=np.float64) - c_t)
    expo = np.clip(np.nan_to_num(expo, nan=MAX_EXPONENT), -MAX_EXPONENT, MAX_EXPONENT)
    lam = np.exp(expo)
    return np.where(np.asarray(d_g) <= d_close, 0.0, lam)


@dataclass(frozen=True)
class DAAC:
    """Danger-aware adaptive composition, eqs. (14)-(16).

    Attributes:
        k_d: decay factor k_D of eq. (16).
        c_t: threshold c_T of eq. (16), in units of V_o.
        d_close: D_g of eq. (15), metres: within it the robot only seeks the goal.
    """

    k_d: float = C.K_D
    c_t: float = C.C_T_COMPOSE
    d_close: float = D_G_DEFAULT
    name: ClassVar[str] = "daac"

    def __post_init__(self) -> None:
        _check("k_d", self.k_d, "a decay factor > 0 (eq. 16)", lo_open=0.0)
        _check("c_t", self.c_t, "a finite threshold in units of V_o (eq. 16)")
        _check("d_close", self.d_close, "a distance >= 0 m (D_g, eq. 15)", lo=0.0)

    def weights(self, v_o: np.ndarray, d_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lam = daac_lambda(v_o, d_g, self.k_d, self.c_t, self.d_close)
        return np.ones_like(lam), lam


@dataclass(frozen=True)
class FixedLambda:
    """``Q_g + c Q_o`` with a constant c (c = 1 is Q-decomposition, eq. 13)."""

    lam: float = 1.0
    name: str = "fixed"

    def __post_init__(self) -> None:
        _check("lam", self.lam, "a weight >= 0 of the Avoidance network", lo=0.0)

    def weights(self, v_o: np.ndarray, d_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = np.shape(v_o)[0]
        return np.ones(n), np.full(n, float(self.lam))


class _ConstantWeights:
    """A rule whose weights (w_g, w_o) never change."""

    w_g: ClassVar[float]
    w_o: ClassVar[float]

    def weights(self, v_o: np.ndarray, d_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = np.shape(v_o)[0]
        return np.full(n, self.w_g), np.full(n, self.w_o)


@dataclass(frozen=True)
class QDecomposition(_ConstantWeights):
    """Q-decomposition, eq. (13) with unit weights: lambda fixed at 1."""

    name: ClassVar[str] = "qd"
    w_g: ClassVar[float] = 1.0
    w_o: ClassVar[float] = 1.0


@dataclass(frozen=True)
class GoalOnly(_ConstantWeights):
    """Only the Goal network decides (it has never seen an obstacle)."""

    name: ClassVar[str] = "goal"
    w_g: ClassVar[float] = 1.0
    w_o: ClassVar[float] = 0.0


@dataclass(frozen=True)
class AvoidOnly(_ConstantWeights):
    """Only the Avoidance network decides (it never heads for the goal)."""

    name: ClassVar[str] = "avoid"
    w_g: ClassVar[float] = 0.0
    w_o: ClassVar[float] = 1.0


def weighs_goal(rule: Rule) -> bool:
    """False only for a rule that gives the Goal skill weight 0 always (avoid-only)."""
    return not (isinstance(rule, _ConstantWeights) and rule.w_g == 0.0)


def weighs_avoid(rule: Rule) -> bool:
    """False only for a rule that gives the Avoidance skill weight 0 always (goal-only,
    a fixed lambda of 0): such a rule needs no Avoidance network."""
    if isinstance(rule, _ConstantWeights):
        return rule.w_o != 0.0
    return not (isinstance(rule, FixedLambda) and rule.lam == 0.0)
