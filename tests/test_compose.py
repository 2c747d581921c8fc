"""Composition rules and the Composer: eqs. (13)-(18), guards, adapters."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from daac.agents.networks import AvoidNet, GoalNet
from daac.compose import (
    DAAC,
    AvoidOnly,
    Composer,
    FixedLambda,
    GoalOnly,
    QDecomposition,
    TorchQModel,
    daac_lambda,
)
from daac.compose.rules import MAX_EXPONENT
from daac.errors import DaacInputError


class TableModel:
    """A QModel returning fixed Q rows and a V computed from the first input column."""

    def __init__(self, q: np.ndarray, v_of: object = None) -> None:
        self.q = np.asarray(q, dtype=np.float64)
        self.v_of = v_of
        self.seen: np.ndarray | None = None

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.seen = np.array(obs)
        n = len(obs)
        v = self.v_of(obs) if callable(self.v_of) else np.zeros(n)
        return np.tile(self.q, (n, 1)), np.asarray(v, dtype=np.float64)


def test_daac_lambda_is_eq_16_beyond_d_g_and_zero_within() -> None:
    v = np.array([-1.0, 0.0, 1.0, 2.5])
    far = np.full(4, 5.0)
    np.testing.assert_allclose(daac_lambda(v, far, 4.0, 1.0, 0.6), np.exp(-4.0 * (v - 1.0)))
    assert daac_lambda(np.array([1.0]), np.array([0.6]), 4.0, 1.0, 0.6)[0] == 0.0  # d <= D_g
    assert daac_lambda(np.array([1.0]), np.array([0.61]), 4.0, 1.0, 0.6)[0] == 1.0


@pytest.mark.parametrize("v", [-1e300, -1e6, np.nan, np.inf, -np.inf, 1e6])
def test_lambda_is_finite_whatever_v_o(v: float) -> None:
    lam = daac_lambda(np.array([v]), np.array([10.0]), 4.0, 1.0, 0.6)
    assert np.isfinite(lam).all() and lam[0] >= 0
    assert lam[0] <= np.exp(MAX_EXPONENT)


def test_nan_v_o_counts_as_danger() -> None:
    lam = daac_lambda(np.array([np.nan]), np.array([10.0]), 4.0, 1.0, 0.6)
    assert lam[0] == pytest.approx(np.exp(MAX_EXPONENT))


@pytest.mark.parametrize(
    ("rule", "w_g", "w_o"),
    [
        (QDecomposition(), 1.0, 1.0),
        (GoalOnly(), 1.0, 0.0),
        (AvoidOnly(), 0.0, 1.0),
        (FixedLambda(0.3), 1.0, 0.3),
    ],
)
def test_fixed_rules(rule: object, w_g: float, w_o: float) -> None:
    g, o = rule.weights(np.zeros(3), np.ones(3))  # type: ignore[attr-defined]
    np.testing.assert_array_equal(g, np.full(3, w_g))
    np.testing.assert_array_equal(o, np.full(3, w_o))


def test_composer_fuses_eq_14_and_picks_argmax_eq_17() -> None:
    # goal prefers action 0, avoidance strongly prefers action 3
    goal = TableModel([1.0, 0.5, 0.2, 0.0, 0.0])
    safe_then_danger = TableModel(
        [0.0, 0.0, 0.0, 1.0, 0.0], v_of=lambda o: np.where(o[:, 0] > 1.0, 3.0, -1.0)
    )
    comp = Composer(goal, safe_then_danger, DAAC(d_close=0.6), d_l=2.0)
    scan = np.array([np.full(108, 3.0), np.full(108, 0.5)])  # first robot safe, second in danger
    goal_obs = np.array([[5.0, 0.0], [5.0, 0.0]])
    d = comp.decide(scan, goal_obs)
    lam = np.exp(-4.0 * (np.array([3.0, -1.0]) - 1.0))
    np.testing.assert_allclose(d.lam, lam)
    np.testing.assert_allclose(d.q, goal.q + lam[:, None] * safe_then_danger.q)
    assert d.action.tolist() == [0, 3]
    assert d.v_o.tolist() == [3.0, -1.0]


def test_scan_is_clipped_to_d_l_before_the_avoidance_network_eq_18() -> None:
    avoid = TableModel(np.zeros(5))
    Composer(TableModel(np.zeros(5)), avoid, QDecomposition(), d_l=2.0).decide(
        np.full((1, 108), 3.7), np.array([[1.0, 0.0]])
    )
    assert avoid.seen is not None and avoid.seen.max() == pytest.approx(2.0)
    Composer(TableModel(np.zeros(5)), avoid, QDecomposition(), d_l=None).decide(
        np.full((1, 108), 3.7), np.array([[1.0, 0.0]])
    )
    assert avoid.seen.max() == pytest.approx(3.7)


def test_near_the_goal_only_the_goal_network_counts() -> None:
    goal = TableModel([1.0, 0.0, 0.0, 0.0, 0.0])
    avoid = TableModel([0.0, 0.0, 0.0, 100.0, 0.0], v_of=lambda o: np.full(len(o), -50.0))
    d = Composer(goal, avoid, DAAC(d_close=0.6)).decide(np.full((1, 108), 0.3), [[0.5, 0.0]])
    assert d.lam[0] == 0.0 and d.action[0] == 0


def test_composer_rejects_non_finite_observations() -> None:
    comp = Composer(TableModel(np.zeros(5)), TableModel(np.zeros(5)), QDecomposition())
    with pytest.raises(ValueError, match="finite"):
        comp.decide(np.full((1, 108), np.nan), np.array([[1.0, 0.0]]))


@pytest.mark.parametrize(
    ("scan", "goal", "match"),
    [
        (np.full((1, 108), -0.1), [[1.0, 0.0]], r"scan: scan 0 beam 0 reads -0\.1 m"),
        (np.full((1, 108), 1.0), [[-1.0, 0.0]], "goal_obs: goal 0 has d_g -1 m"),
        (np.ones((1, 108), bool), [[1.0, 0.0]], r"scan: scan is not real numbers \(booleans"),
        ([["1.5"] * 108], [[1.0, 0.0]], r"scan: scan is not real numbers \(strings"),
        (np.full((1, 108), 1.0), [[1.0 + 1j, 0.0]], r"goal_obs is not real numbers \(complex"),
        (np.full((1, 108), 1e300), [[1.0, 0.0]], r"scan holds 1e\+300, beyond float32's range"),
    ],
    ids=["negative-range", "negative-d_g", "bool-scan", "str-scan", "complex-goal", "scan-1e300"],
)
def test_composer_rejects_what_no_sensor_gives(scan: object, goal: object, match: str) -> None:
    """Before, the torch path drove on a negative range or d_g, read booleans as 1 / 0 m,
    parsed strings and dropped an imaginary part; now it refuses them as the exported
    Navigator does, by the same checks (daac.runtime.inputs)."""
    comp = Composer(TableModel(np.zeros(5)), TableModel(np.zeros(5)), QDecomposition())
    with pytest.raises(DaacInputError, match=match):
        comp.decide(scan, goal)  # type: ignore[arg-type]
    comp.decide(np.zeros((1, 108)), [[0.0, 0.0]])  # a zero range and d_g 0 are valid


def test_composer_reads_a_tensor_that_requires_grad() -> None:
    """Before, torch's RuntimeError (np.asarray refuses such a tensor); it is read detached."""
    comp = Composer(TableModel([0.0, 0.0, 1.0, 0.0, 0.0]), None, GoalOnly())
    scan = torch.full((1, 108), 1.5, requires_grad=True)
    goal = torch.tensor([[1.0, 0.0]], requires_grad=True)
    assert comp.decide(scan, goal).action[0] == 2
    half = comp.decide(scan.to(torch.bfloat16), goal.to(torch.float16))  # no numpy bfloat16
    assert half.action[0] == 2
    with pytest.raises(DaacInputError, match=r"scan is not real numbers \(booleans"):
        comp.decide(torch.ones((1, 108), dtype=torch.bool), goal)
    with pytest.raises(DaacInputError, match=r"scan holds -1e\+300, beyond float32's range"):
        comp.decide(torch.full((1, 108), -1e300, dtype=torch.float64), goal)


def test_torch_adapter_matches_the_networks() -> None:
    torch.manual_seed(0)
    goal, avoid = GoalNet(), AvoidNet()
    comp = Composer(TorchQModel(goal), TorchQModel(avoid), DAAC())
    rng = np.random.default_rng(0)
    scan = rng.uniform(0.06, 4.0, size=(7, 108)).astype(np.float32)
    g = np.column_stack([rng.uniform(0, 5, 7), rng.uniform(-3, 3, 7)]).astype(np.float32)
    d = comp.decide(scan, g)
    with torch.no_grad():
        q_o, v_o = avoid.q_and_v(torch.as_tensor(np.minimum(scan, 2.0)))
        q_g = goal(torch.as_tensor(g))
    np.testing.assert_allclose(d.q_o, q_o.numpy(), rtol=1e-6)
    np.testing.assert_allclose(d.v_o, v_o.numpy(), rtol=1e-6)
    np.testing.assert_allclose(d.q_g, q_g.numpy(), rtol=1e-6)
    assert d.action.shape == (7,) and d.action.dtype.kind == "i"
