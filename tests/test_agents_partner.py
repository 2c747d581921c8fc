"""Composed targets (`seek_target: composed`): rule, targets, behaviour, replay rows.

Resume is tested with the seeker's (tests/test_agents_seeker.py)."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from daac.agents.config import DEPLOYED_C_T, DEPLOYED_D_G, PRESETS, DQNConfig
from daac.agents.dqn import _Trainer, td_targets
from daac.agents.networks import DuelingNet, build_network
from daac.agents.partner import (
    GOAL_D,
    GOAL_Q,
    NO_GOAL,
    SCAN,
    PartnerRule,
    partner_targets,
    stored_obs,
)
from daac.agents.replay import Batch
from daac.compose.rules import daac_lambda
from daac.errors import DaacInputError
from daac.eval.setups import PARTNER_C_T, PARTNER_D_G, SEEK_C_T, SEEK_D_G, SEEK_K_D
from test_agents_seeker import _config as _tiny_config

RULE = PartnerRule(k_d=1.0, c_t=5.0, d_close=1.0)


def test_the_torch_rule_is_the_composition_rule() -> None:
    """A copy of eqs. (15)-(16) must not drift from daac.compose.rules.daac_lambda."""
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.normal(4.0, 3.0, 200), [np.nan, -1e9, 1e9]])
    d = rng.uniform(0.0, 3.0, v.size)
    for k_d, c_t, d_close in [(1.0, 5.0, 1.0), (4.0, 1.0, 1.5), (2.5, 8.5, 0.0)]:
        rule = PartnerRule(k_d, c_t, d_close)
        got = rule.lam(torch.from_numpy(v), torch.from_numpy(d)).numpy()
        np.testing.assert_allclose(got, daac_lambda(v, d, k_d, c_t, d_close), rtol=1e-12)
        q_g, q_o = rng.normal(size=(v.size, 5)), rng.normal(size=(v.size, 5))
        fused = q_g + daac_lambda(v, d, k_d, c_t, d_close)[:, None] * q_o
        acts = rule.actions(*(torch.from_numpy(x) for x in (q_g, q_o, v, d))).numpy()
        np.testing.assert_array_equal(acts, fused.argmax(axis=1))


@contextlib.contextmanager
def _tiny_trainer(preset: str, tmp_path: Path) -> Iterator[_Trainer]:
    """A tiny composed-target trainer of ``preset`` (closed on exit)."""
    trainer = _Trainer(
        _tiny_config(preset, seek_prob=1.0, n_step=1),
        tmp_path / "run",
        resume=False,
        progress=False,
    )
    try:
        yield trainer
    finally:
        trainer.close()


def test_the_seek_setups_constants_are_the_presets() -> None:
    cfg = PRESETS["fast_avoid_partner"]
    assert (cfg.partner_k_d, cfg.partner_c_t, cfg.partner_d_g) == (SEEK_K_D, SEEK_C_T, SEEK_D_G)
    assert cfg.seek_target == "composed" and cfg.seek_prob == 1.0


def test_the_deployed_preset_trains_with_session_13s_partner_constants(tmp_path: Path) -> None:
    """fast_avoid_partner_deployed is fast_avoid_partner with the c_T (3) and D_g (0.5 m)
    the `partner` setup deployed in session 13 in its composed targets, seek's k_D kept,
    and the trainer's rule reads them."""
    base, deployed = PRESETS["fast_avoid_partner"], PRESETS["fast_avoid_partner_deployed"]
    assert (deployed.partner_k_d, deployed.partner_c_t, deployed.partner_d_g) == (1.0, 3.0, 0.5)
    assert (DEPLOYED_C_T, DEPLOYED_D_G) == (PARTNER_C_T, PARTNER_D_G)  # what `partner` deploys
    assert dataclasses.replace(deployed, partner_c_t=SEEK_C_T, partner_d_g=SEEK_D_G) == base
    with _tiny_trainer("fast_avoid_partner_deployed", tmp_path) as trainer:
        assert trainer.partner == PartnerRule(k_d=1.0, c_t=3.0, d_close=0.5)


def test_the_cautious_preset_trains_at_c_t_7(tmp_path: Path) -> None:
    """fast_avoid_partner_cautious is fast_avoid_partner with c_T 7 in its composed targets
    (session 13's third look), and the trainer's rule reads it."""
    base, cautious = PRESETS["fast_avoid_partner"], PRESETS["fast_avoid_partner_cautious"]
    assert (cautious.partner_k_d, cautious.partner_c_t, cautious.partner_d_g) == (1.0, 7.0, 1.0)
    assert dataclasses.replace(cautious, partner_c_t=SEEK_C_T) == base
    with _tiny_trainer("fast_avoid_partner_cautious", tmp_path) as trainer:
        assert trainer.partner == PartnerRule(k_d=1.0, c_t=7.0, d_close=1.0)


def test_the_worlds_preset_changes_only_the_worlds(tmp_path: Path) -> None:
    """fast_avoid_partner_worlds is fast_avoid_partner in `partner-worlds` (session 12)."""
    base, worlds = PRESETS["fast_avoid_partner"], PRESETS["fast_avoid_partner_worlds"]
    assert worlds.env_kwargs == {**base.env_kwargs, "scenario": "partner-worlds"}
    assert dataclasses.replace(worlds, env_kwargs=base.env_kwargs) == base
    with _tiny_trainer("fast_avoid_partner_worlds", tmp_path) as trainer:
        assert trainer.partner is not None
        for _ in range(150):
            trainer.step()
        assert np.isfinite(trainer.obs).all() and trainer.obs.max() <= 2.0


def _net(seed: int) -> DuelingNet:
    torch.manual_seed(seed)
    return build_network({"kind": "avoid", "num_actions": 5, "value": [8], "advantage": [8]})


def _batch(scan: np.ndarray, q_g: np.ndarray, d_g: np.ndarray) -> Batch:
    n = len(scan)
    obs = stored_obs(scan, q_g, d_g)
    return Batch(
        obs=obs,
        actions=np.zeros(n, dtype=np.int64),
        rewards=np.full(n, 0.5, dtype=np.float32),
        next_obs=obs,
        terminated=np.zeros(n, dtype=np.float32),
        discount=np.full(n, 0.9, dtype=np.float32),
    )


def test_targets_bootstrap_on_the_composed_action() -> None:
    """The online network picks (its Q_o and V_o, as at run time), the target one values."""
    net, target = _net(3), _net(4)
    rng = np.random.default_rng(1)
    scan = rng.uniform(0.2, 2.0, size=(64, 108)).astype(np.float32)
    with torch.no_grad():
        q_o, v_o = net.q_and_v(torch.from_numpy(scan))
        q_t = target(torch.from_numpy(scan))
    greedy = q_o.argmax(dim=1)
    # a Goal network that strongly prefers the Avoidance network's worst action
    q_g = np.zeros((64, 5), dtype=np.float32)
    q_g[np.arange(64), q_o.argmin(dim=1).numpy()] = 100.0
    far, near = np.full(64, 3.0), np.full(64, 0.5)
    rule = PartnerRule(k_d=1.0, c_t=float(v_o.mean()), d_close=1.0)

    def composed(d: np.ndarray) -> torch.Tensor:
        return rule.actions(torch.from_numpy(q_g), q_o, v_o, torch.from_numpy(d))

    def expected(act: torch.Tensor) -> torch.Tensor:
        return 0.5 + 0.9 * q_t.gather(1, act.unsqueeze(1)).squeeze(1)

    got = partner_targets(_batch(scan, q_g, far), target, net, rule)
    torch.testing.assert_close(got, expected(composed(far)))
    # within D_g the composed robot only seeks the goal: the Goal network's pick
    got = partner_targets(_batch(scan, q_g, near), target, net, rule)
    torch.testing.assert_close(got, expected(torch.from_numpy(q_g.argmax(axis=1))))
    # no known waypoint: the greedy target, exactly eq. (7)'s (double DQN form)
    none = np.full(64, NO_GOAL)
    got = partner_targets(_batch(scan, q_g, none), target, net, rule)
    torch.testing.assert_close(got, expected(greedy))
    plain = dataclasses.replace(_batch(scan, q_g, none), next_obs=scan)
    torch.testing.assert_close(got, td_targets(plain, target, net))
    # the test can tell the two actions apart, and which network picks
    assert not torch.equal(composed(far), greedy)
    assert not torch.equal(greedy, q_t.argmax(dim=1))


def _config(**kw: object) -> DQNConfig:
    """The seeker tests' tiny run, of fast_avoid_partner, one-step returns."""
    return _tiny_config("fast_avoid_partner", **{"seek_prob": 1.0, "n_step": 1, **kw})


def test_behaviour_is_the_composed_robot_and_rows_carry_the_goal(tmp_path: Path) -> None:
    trainer = _Trainer(_config(), tmp_path / "run", resume=False, progress=False)
    try:
        seeker, rule = trainer.seeker, trainer.partner
        assert seeker is not None and rule is not None
        ended = 0
        for _ in range(120):
            q_g, d_g = seeker.q_values(trainer.pose)
            with torch.no_grad():
                q_o, v_o = trainer.model.q_and_v(torch.from_numpy(trainer.obs).float())
            want = rule.actions(torch.from_numpy(q_g), q_o, v_o, torch.from_numpy(d_g)).numpy()
            np.testing.assert_array_equal(trainer.select_actions(0.0), want)
            pos = trainer.buffer.pos
            trainer.step()
            rows = (pos + np.arange(4)) % trainer.buffer.capacity
            nxt = trainer.buffer.next_obs
            assert isinstance(nxt, dict)
            d_next = nxt[GOAL_D][rows, 0]
            done = trainer.ep_length == 0  # the episodes this step ended
            np.testing.assert_array_equal(d_next == NO_GOAL, done)
            ended += int(done.sum())
            q_now, d_now = seeker.q_values(trainer.pose)
            np.testing.assert_allclose(d_next[~done], d_now[~done], rtol=1e-6)
            np.testing.assert_allclose(nxt[GOAL_Q][rows][~done], q_now[~done], rtol=1e-6)
            np.testing.assert_array_equal(nxt[SCAN][rows].shape, (4, 108))
        assert ended > 0  # the untrained robots crash within 120 steps
    finally:
        trainer.close()


def test_seek_prob_below_one_mixes_composed_and_greedy_actions(tmp_path: Path) -> None:
    trainer = _Trainer(_config(seek_prob=0.5), tmp_path / "run", resume=False, progress=False)
    try:
        seeker, rule = trainer.seeker, trainer.partner
        assert seeker is not None and rule is not None
        seek = np.array([True, False, True, False])
        q_g, d_g = seeker.q_values(trainer.pose)
        with torch.no_grad():
            q_o, v_o = trainer.model.q_and_v(torch.from_numpy(trainer.obs).float())
        want = rule.actions(torch.from_numpy(q_g), q_o, v_o, torch.from_numpy(d_g)).numpy()
        want = np.where(seek, want, q_o.argmax(dim=1).numpy())
        np.testing.assert_array_equal(trainer._partner_actions(seek), want)
    finally:
        trainer.close()


def test_composed_needs_seeking_and_the_goal_networks_actions(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match=r"seek_target.*'greedy' when seek_prob is 0"):
        DQNConfig(seek_target="composed")
    with pytest.raises(DaacInputError, match=r"partner_c_t.*nan|partner_c_t.*finite"):
        DQNConfig(seek_target="composed", seek_prob=1.0, partner_c_t=float("nan"))
    with pytest.raises(DaacInputError, match=r"partner_k_d: .*unset: seek_target is 'greedy'"):
        DQNConfig(partner_k_d=2.5)
    with pytest.raises(DaacInputError, match=r"seek_prob: .*expected 0 off daac/ObstacleAvoid"):
        dataclasses.replace(PRESETS["fast_e2e"], seek_prob=0.5, seek_target="composed")
    with pytest.raises(DaacInputError, match="seek_target"):
        DQNConfig(seek_target="composed-ish", seek_prob=0.5)  # type: ignore[arg-type]
    spin = _config(env_kwargs={"scenario": "cluttered-dense", "action_set": "spin-stop"})
    with pytest.raises(DaacInputError, match=r"seek_target: the Goal network 'goal' has 5 actions"):
        _Trainer(spin, tmp_path / "spin", resume=False, progress=False)


def test_td_update_values_with_the_target_and_picks_with_the_online_net(tmp_path: Path) -> None:
    """The trainer's loss is against partner_targets(batch, target, online): not the reverse."""
    trainer = _Trainer(_config(), tmp_path / "run", resume=False, progress=False)
    try:
        while len(trainer.buffer) < 256:
            trainer.step()
        with torch.no_grad():
            for p in trainer.target.parameters():  # make the two networks differ
                p.add_(0.1 * torch.randn_like(p))
        for group in trainer.optimizer.param_groups:
            group["lr"] = 0.0
        batch = trainer.buffer.sample(64, np.random.default_rng(5))
        assert trainer.partner is not None and isinstance(batch.obs, dict)
        q = trainer.model(torch.from_numpy(batch.obs[SCAN]))
        q = q.gather(1, torch.from_numpy(batch.actions).unsqueeze(1)).squeeze(1).detach()

        def loss(target: DuelingNet, online: DuelingNet) -> float:
            y = partner_targets(batch, target, online, trainer.partner)  # type: ignore[arg-type]
            return float(trainer.loss_fn(q, y))

        got = trainer.td_update(batch)[0]
        assert got == pytest.approx(loss(trainer.target, trainer.model), rel=1e-6)
        assert got != pytest.approx(loss(trainer.model, trainer.target), rel=1e-3)
    finally:
        trainer.close()
