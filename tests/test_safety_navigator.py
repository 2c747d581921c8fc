"""The shield in front of the torch-free runtime (daac.safety.navigator): same actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.runtime import Navigator
from daac.safety import ShieldConfig
from daac.safety.navigator import ShieldedNavigator, navigator_shield
from daac.sim.config import LidarConfig, RobotConfig


@pytest.fixture(scope="module")
def snav(tmp_path_factory: pytest.TempPathFactory) -> ShieldedNavigator:
    folder = tmp_path_factory.mktemp("snav") / "seek"
    return ShieldedNavigator.load(export_navigator(folder, setup_named("seek")), backend="numpy")


def _scans(n: int, beams: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Scans with close clutter (so the shield has to act) and goals."""
    rng = np.random.default_rng(seed)
    scans = rng.uniform(0.15, 2.0, (n, beams)).astype(np.float32)
    scans[rng.random((n, beams)) < 0.5] = 2.0
    goals = np.stack([rng.uniform(0.3, 5, n), rng.uniform(-np.pi, np.pi, n)], 1)
    return scans, goals.astype(np.float32)


def test_act_agrees_with_the_batched_path_and_the_torch_policy(snav: ShieldedNavigator) -> None:
    scans, goals = _scans(300, snav.nav.lidar.beams)
    one = np.array([snav.act(s, g) for s, g in zip(scans, goals, strict=True)])
    d, batch = snav.decide(scans, goals)
    np.testing.assert_array_equal(one, batch)
    assert np.mean(one != d.action) > 0.05  # the shield really overrode the navigator
    torch_pol = make_policy("daac", setup="seek", shield=True)  # eval path: torch + ShieldedPolicy
    torch_pol.reset(len(scans))
    ref = torch_pol.act({"scan": scans, "goal": goals})
    # float32 networks on two backends: Q ties aside, the same actions
    assert np.mean(ref == batch) > 0.99


@pytest.mark.parametrize("nearest", [False, True])
def test_goal_rank_on_the_robot_matches_the_eval_policy(
    snav: ShieldedNavigator, nearest: bool
) -> None:
    """``ShieldConfig(rank="goal")``: act, decide and the torch eval path run the same actions."""
    cfg = ShieldConfig(rank="goal", nearest=nearest)
    nav = ShieldedNavigator(snav.nav, cfg)
    scans, goals = _scans(300, snav.nav.lidar.beams, seed=3)
    one = np.array([nav.act(s, g) for s, g in zip(scans, goals, strict=True)])
    _, batch = nav.decide(scans, goals)
    np.testing.assert_array_equal(one, batch)
    _, fused = ShieldedNavigator(snav.nav, ShieldConfig(nearest=nearest)).decide(scans, goals)
    assert np.any(batch != fused)  # the ranking matters on these scans
    torch_pol = make_policy("daac", setup="seek", shield=cfg)
    torch_pol.reset(len(scans))
    ref = torch_pol.act({"scan": scans, "goal": goals})
    assert np.mean(ref == batch) > 0.99


def test_navigator_shield_is_the_eval_shield(snav: ShieldedNavigator) -> None:
    sh = navigator_shield(snav.nav)
    assert sh.robot == RobotConfig()
    np.testing.assert_allclose(sh.lidar.angles, LidarConfig().angles, atol=1e-9)


def test_decide_one_equals_decide(snav: ShieldedNavigator) -> None:
    sh = snav.shield
    scans, _ = _scans(200, sh.lidar.beams, seed=1)
    rng = np.random.default_rng(2)
    rank = rng.normal(size=(len(scans), len(sh.actions)))
    prop = rng.integers(0, len(sh.actions), len(scans))
    ref = sh.decide(scans.astype(np.float64), prop, rank).action
    got = [
        sh.decide_one(s.astype(np.float64), int(p), r)
        for s, p, r in zip(scans, prop, rank, strict=True)
    ]
    np.testing.assert_array_equal(ref, got)
    ref0 = sh.decide(scans.astype(np.float64), prop).action
    got0 = [sh.decide_one(s.astype(np.float64), int(p)) for s, p in zip(scans, prop, strict=True)]
    np.testing.assert_array_equal(ref0, got0)


def test_load_reads_an_export(tmp_path: Path) -> None:
    folder = export_navigator(tmp_path / "x", setup_named("seek"))
    s = ShieldedNavigator.load(folder)
    assert isinstance(s.nav, Navigator)
    assert s.velocity(0) == s.nav.velocity(0)


def test_recovery_on_the_robot_matches_the_eval_policy(snav: ShieldedNavigator) -> None:
    """``actions="spin-stop"`` behind a Table 1 export: act, decide and the torch eval path
    run the same actions, some of them the shield's own (stop, rotate in place)."""
    nav = ShieldedNavigator(snav.nav, actions="spin-stop")
    assert len(nav.actions) == 8 and nav.velocity(6) == (0.0, 0.6)
    scans, goals = _scans(300, snav.nav.lidar.beams, seed=5)
    scans[::3] = np.minimum(scans[::3], 0.21)  # a wall 3 cm from the disc: nothing moves

    def fresh(s: np.ndarray, g: np.ndarray) -> int:  # act is one robot: it holds its turn
        nav.reset()
        return nav.act(s, g)

    one = np.array([fresh(s, g) for s, g in zip(scans, goals, strict=True)])
    _, batch = nav.decide(scans, goals)
    np.testing.assert_array_equal(one, batch)
    assert np.isin(batch, [6, 7]).any() and batch.max() < 8
    held = [nav.act(scans[i], goals[i]) for i in range(0, 300, 3)]  # one robot, wall after wall
    assert len(set(held)) == 1 and held[0] in (6, 7)  # it keeps turning the same way
    torch_pol = make_policy("daac", setup="seek", shield=True, shield_actions="spin-stop")
    torch_pol.reset(len(scans))
    ref = torch_pol.act({"scan": scans, "goal": goals})
    assert np.mean(ref == batch) > 0.99


def test_recovery_table_must_extend_the_export(snav: ShieldedNavigator) -> None:
    from daac.errors import DaacInputError

    with pytest.raises(DaacInputError, match="shield_actions"):
        ShieldedNavigator(snav.nav, actions=[[0.0, 0.0], [0.4, 0.0]])
    with pytest.raises(DaacInputError, match="spin-stop"):  # a typo: the nearest set named
        ShieldedNavigator(snav.nav, actions="spin-stp")
