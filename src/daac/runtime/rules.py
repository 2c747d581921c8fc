"""Composition rules on numpy, read from an exported folder's ``rule`` entry.

The same arithmetic as :mod:`daac.compose.rules` (whose package imports torch,
so the runtime keeps its own copy; tests/test_runtime.py checks that both give
the same weights): fused ``Q = w_g Q_g + w_o Q_o`` (eq. 14), action argmax (eq. 17).

* ``daac`` (eqs. 15-16): ``w_g = 1``, ``w_o = 0`` if ``d_g <= d_close`` else
  ``exp(clip(-k_d (V_o - c_t), -max_exponent, max_exponent))``;
* ``qd``: (1, 1); ``goal``: (1, 0); ``avoid``: (0, 1); ``fixed``: (1, lam).

A ``daac`` rule may carry ``planner_c_t``, the c_T it runs with behind a global
planner (the setup's ``planner_c_t``; :meth:`RuntimeRule.behind_planner`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from daac.errors import DaacInputError, reject_misspelt_keys, unknown_choice
from daac.runtime.inputs import finite_number

MAX_EXPONENT: float = 60.0  # same bound as daac.compose.rules.MAX_EXPONENT
CONSTANT_WEIGHTS: dict[str, tuple[float, float]] = {
    "qd": (1.0, 1.0),
    "goal": (1.0, 0.0),
    "avoid": (0.0, 1.0),
}
RULE_NAMES = ("daac", "qd", "goal", "avoid", "fixed")
RULE_KEYS: dict[str, tuple[str, ...]] = {  # what RuntimeRule.to_json writes for each rule
    "daac": ("name", "k_d", "c_t", "d_close", "max_exponent", "planner_c_t"),
    "fixed": ("name", "lam"),
    **{name: ("name", "w_g", "w_o") for name in CONSTANT_WEIGHTS},
}


@dataclass(frozen=True)
class RuntimeRule:
    """A composition rule: ``weights(v_o, d_g) -> (w_g, w_o)``, arrays of shape (N,).

    Attributes:
        name: daac | qd | goal | avoid | fixed.
        k_d, c_t, d_close, max_exponent: eqs. (15)-(16) constants (daac only).
        lam: the constant lambda (fixed only).
        planner_c_t: c_T while a global planner's path leads (daac only; None: ``c_t``).
    """

    name: str
    k_d: float = 0.0
    c_t: float = 0.0
    d_close: float = 0.0
    max_exponent: float = MAX_EXPONENT
    lam: float = 1.0
    planner_c_t: float | None = None

    def behind_planner(self) -> RuntimeRule:
        """This rule as it runs on a global planner's path: c_T = ``planner_c_t`` if set."""
        if self.planner_c_t is None:
            return self
        return replace(self, c_t=self.planner_c_t)

    def weights(self, v_o: np.ndarray, d_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(w_g, w_o) in float64 for V_o (N,) and d_g (N,) metres."""
        n = v_o.shape[0]
        if self.name == "daac":
            expo = (v_o.astype(np.float64) - self.c_t) * -self.k_d
            # fmin maps a NaN V_o to the bound (the most dangerous value), as compose does
            expo = np.fmax(np.fmin(expo, self.max_exponent), -self.max_exponent)
            lam = np.exp(expo, out=expo)
            lam[d_g <= self.d_close] = 0.0
            return np.ones(n), lam
        if self.name == "fixed":
            return np.ones(n), np.full(n, self.lam)
        w_g, w_o = CONSTANT_WEIGHTS[self.name]
        return np.full(n, w_g), np.full(n, w_o)

    def lam_one(self, v_o: float, d_g: float) -> tuple[float, float]:
        """(w_g, w_o) of one robot, on Python floats (the fast path of Navigator.act)."""
        if self.name == "daac":
            if d_g <= self.d_close:
                return 1.0, 0.0
            expo = -self.k_d * (v_o - self.c_t)
            expo = self.max_exponent if math.isnan(expo) else expo
            return 1.0, math.exp(min(max(expo, -self.max_exponent), self.max_exponent))
        if self.name == "fixed":
            return 1.0, self.lam
        return CONSTANT_WEIGHTS[self.name]

    def to_json(self) -> dict[str, Any]:
        """The ``rule`` entry of navigator.json."""
        if self.name == "daac":
            return {
                "name": "daac",
                "k_d": self.k_d,
                "c_t": self.c_t,
                "d_close": self.d_close,
                "max_exponent": self.max_exponent,
                "planner_c_t": self.planner_c_t,
            }
        if self.name == "fixed":
            return {"name": "fixed", "lam": self.lam}
        w_g, w_o = CONSTANT_WEIGHTS[self.name]
        return {"name": self.name, "w_g": w_g, "w_o": w_o}


# exp(700) ~ 1e304 is near float64's largest number: past it lambda is inf and the
# fused Q (eq. 14) inf or NaN, so an exported max_exponent must stay below it.
MAX_EXPONENT_LIMIT: float = 700.0


def _number(
    entry: Mapping[str, Any],
    key: str,
    expected: str = "a finite number",
    *,
    lo: float | None = None,
    lo_open: float | None = None,
    hi: float | None = None,
) -> float:
    """``entry[key]`` as a float: finite, >= ``lo``, > ``lo_open`` and <= ``hi`` (those
    given), else one DaacInputError naming ``rule.<key>`` and ``expected``; the same
    bounds as :mod:`daac.compose.rules`, so an edited export is refused as the CLI is."""
    v = entry.get(key)
    if not finite_number(v, lo=lo, lo_open=lo_open, hi=hi):
        raise DaacInputError(f"rule.{key} is {v!r}", field=f"rule.{key}", expected=expected)
    return float(v)


def _optional_number(entry: Mapping[str, Any], key: str) -> float | None:
    """``entry[key]`` as a float, None when it is null or absent (an older export)."""
    return None if entry.get(key) is None else _number(entry, key)


def _constant_weights(entry: Mapping[str, Any], name: str) -> None:
    """A ``qd`` / ``goal`` / ``avoid`` entry's ``w_g`` and ``w_o``, when given, are the rule's
    constants: they are written for other readers and not read here, so an edited one
    would be ignored without a word."""
    for key, want in zip(("w_g", "w_o"), CONSTANT_WEIGHTS[name], strict=True):
        if key in entry and entry[key] != want:
            raise DaacInputError(
                f"rule.{key} is {entry[key]!r}",
                field=f"rule.{key}",
                expected=f"{want:g} for rule {name!r} (another weight: rule 'fixed' with lam)",
            )


def rule_from_json(entry: Any) -> RuntimeRule:
    """The rule of a navigator.json ``rule`` entry; one DaacInputError if it is malformed."""
    if not isinstance(entry, Mapping) or not isinstance(entry.get("name"), str):
        raise DaacInputError(
            "rule has no name", field="rule", expected='{"name": ' + "|".join(RULE_NAMES) + "}"
        )
    name = entry["name"]
    if name not in RULE_NAMES:
        raise unknown_choice("rule", name, RULE_NAMES, field="rule.name")
    reject_misspelt_keys(entry, RULE_KEYS[name], prefix="rule.")  # e.g. planner_c_t misspelt
    if name == "daac":
        return RuntimeRule(
            "daac",
            k_d=_number(entry, "k_d", "a decay factor > 0 (eq. 16)", lo_open=0.0),
            c_t=_number(entry, "c_t", "a finite threshold in units of V_o (eq. 16)"),
            d_close=_number(entry, "d_close", "a distance >= 0 m (D_g, eq. 15)", lo=0.0),
            max_exponent=_number(
                entry,
                "max_exponent",
                f"an exponent bound in (0, {MAX_EXPONENT_LIMIT:g}] (eq. 16; daac writes "
                f"{MAX_EXPONENT:g})",
                lo_open=0.0,
                hi=MAX_EXPONENT_LIMIT,
            )
            if "max_exponent" in entry
            else MAX_EXPONENT,
            planner_c_t=_optional_number(entry, "planner_c_t"),
        )
    if name == "fixed":
        return RuntimeRule(
            "fixed", lam=_number(entry, "lam", "a weight >= 0 of the Avoidance network", lo=0.0)
        )
    _constant_weights(entry, name)
    return RuntimeRule(name)
