"""DQN trainer: SAME_STEP truncation handling, determinism, resume, files, a learning test."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
import pytest
import safetensors.torch
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from daac.agents.checkpoint import load_checkpoint, load_training_state
from daac.agents.config import DQNConfig, config_from_dict
from daac.agents.dqn import TrainProgress, real_next_obs, td_targets, train
from daac.agents.replay import Batch
from daac.errors import DaacInputError


class Corridor(gymnasium.Env):
    """1-D corridor of ``length`` cells: start at 0 or 1, action 1 = right, 0 = left.

    Reaching ``length`` terminates with +1; every other step costs 0.01. A
    random walk rarely gets there within the time limit; walking right does
    in ``length`` steps (return 1 - 0.01 * (length - 1)).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, length: int = 6, dict_obs: bool = False) -> None:
        self.length = length
        self.dict_obs = dict_obs
        box = spaces.Box(0.0, float(length), shape=(2,), dtype=np.float32)
        self.observation_space = (
            spaces.Dict({"scan": spaces.Box(0.0, float(length), (8,), np.float32), "goal": box})
            if dict_obs
            else box
        )
        self.action_space = spaces.Discrete(2)
        self.x = 0

    def _obs(self) -> Any:
        v = np.array([self.x, self.length - self.x], dtype=np.float32)
        if self.dict_obs:
            return {"scan": np.full(8, self.length - self.x, np.float32), "goal": v}
        return v

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.x = int(self.np_random.integers(0, 2))
        return self._obs(), {}

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        self.x = max(self.x + (1 if int(action) == 1 else -1), 0)
        reached = self.x >= self.length
        return self._obs(), 1.0 if reached else -0.01, reached, False, {}


def _vector_corridor(num_envs: int, max_episode_steps: int = 40, **kw: Any) -> SyncVectorEnv:
    """A 'native' vector entry point (SAME_STEP), as the daac envs register."""
    return SyncVectorEnv(
        [
            lambda: gymnasium.wrappers.TimeLimit(Corridor(**kw), max_episode_steps)
            for _ in range(num_envs)
        ],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )


gymnasium.register("daac_test/Corridor-v0", entry_point=Corridor, max_episode_steps=40)
gymnasium.register(
    "daac_test/VecCorridor-v0",
    entry_point=Corridor,
    vector_entry_point=_vector_corridor,
    max_episode_steps=40,
)


class Ticker(gymnasium.Env):
    """Action-blind clock for hand-computed returns: obs (k, flag), reward 10**k from step k.

    ``terminate_at`` ends the episode on reaching k = terminate_at (flag 1);
    without it (flag 0) only the TimeLimit ends episodes, by truncation.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, terminate_at: int | None = None) -> None:
        self.terminate_at = terminate_at
        self.observation_space = spaces.Box(0.0, 100.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.k = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.k, self.terminate_at is not None], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.k = 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        reward = 10.0**self.k
        self.k += 1
        return self._obs(), reward, self.k == self.terminate_at, False, {}


def _vector_tickers(num_envs: int, max_episode_steps: int = 4) -> SyncVectorEnv:
    """Even sub-envs terminate after 2 steps, odd ones are truncated after max_episode_steps."""
    return SyncVectorEnv(
        [
            lambda i=i: gymnasium.wrappers.TimeLimit(
                Ticker(terminate_at=2 if i % 2 == 0 else None), max_episode_steps
            )
            for i in range(num_envs)
        ],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )


gymnasium.register(
    "daac_test/VecTicker-v0",
    entry_point=Ticker,
    vector_entry_point=_vector_tickers,
    max_episode_steps=4,
)

MLP = {"kind": "mlp", "shared": [32], "value": [32], "advantage": [32], "obs_scale": 6.0}
NAV = {
    "kind": "nav",
    "convs": [[4, 3, 2, 1]],
    "goal_layers": [16],
    "shared": [32],
    "value": [32],
    "advantage": [32],
    "obs_scale": 6.0,
}


def _config(**kw: Any) -> DQNConfig:
    base = DQNConfig(
        env_id="daac_test/Corridor-v0",
        num_envs=4,
        total_episodes=200,
        max_episode_steps=40,
        learning_rate=1e-3,
        buffer_size=4000,
        batch_size=32,
        learning_starts=200,
        train_freq=4,
        target_update_period=100,
        loss="huber",
        max_grad_norm=10.0,
        exploration_fraction=0.5,
        network=MLP,
        seed=3,
        log_every_updates=50,
        checkpoint_every_updates=0,
    )
    return dataclasses.replace(base, **kw)


def _weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return safetensors.torch.load((run_dir / "model" / "model.safetensors").read_bytes())


def _rows(path: Path, drop: tuple[str, ...]) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(fh)]


# -- SAME_STEP autoreset ---------------------------------------------------------------------


def test_real_next_obs_uses_final_obs_on_truncation() -> None:
    envs = _vector_corridor(3, max_episode_steps=3, length=100)
    envs.reset(seed=0)
    for _ in range(3):
        nxt, _, term, trunc, infos = envs.step(np.ones(3, dtype=np.int64))
    assert trunc.all() and not term.any()
    real = real_next_obs(nxt, infos, term | trunc)
    expected = np.stack(list(infos["final_obs"]))
    assert np.array_equal(real, expected)
    assert not np.array_equal(real, nxt)  # nxt already holds the reset observations
    assert np.all(real[:, 0] >= 3)
    untouched = real_next_obs(nxt, infos, np.zeros(3, dtype=bool))
    assert untouched is nxt
    with pytest.raises(RuntimeError, match="final_obs"):
        real_next_obs(nxt, {}, np.ones(3, dtype=bool))


def test_dict_real_next_obs() -> None:
    envs = _vector_corridor(2, max_episode_steps=2, length=100, dict_obs=True)
    envs.reset(seed=0)
    envs.step(np.ones(2, dtype=np.int64))
    nxt, _, term, trunc, infos = envs.step(np.ones(2, dtype=np.int64))
    real = real_next_obs(nxt, infos, term | trunc)
    for i in range(2):
        assert np.array_equal(real["goal"][i], infos["final_obs"][i]["goal"])


def test_truncated_transitions_are_bootstrapped_and_keep_their_true_successor(
    tmp_path: Path,
) -> None:
    cfg = _config(
        env_kwargs={"length": 100}, max_episode_steps=5, total_episodes=40, learning_starts=50
    )
    train(cfg, tmp_path, progress=False)
    _, arrays, meta = load_training_state(tmp_path / "state")
    n = meta["replay"]["size"]
    assert n == 40 * 5
    assert not arrays["replay.terminated"].any()  # truncation is not termination
    step = arrays["replay.next_obs"][:, 0] - arrays["replay.obs"][:, 0]
    assert set(np.unique(step).tolist()) <= {-1.0, 0.0, 1.0}  # never the reset obs


# -- n-step returns ---------------------------------------------------------------------------


class _DoubledQ(torch.nn.Module):
    """Q(s) = (k, 2k) for obs (k, flag): max_a Q = 2k, Q(s, 0) = k."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.stack([obs[:, 0], 2 * obs[:, 0]], dim=1)


class _FlippedQ(_DoubledQ):
    """Q(s) = (2k, k): prefers action 0."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return super().forward(obs).flip(1)


def test_three_step_targets_by_hand(tmp_path: Path) -> None:
    """n = 3, gamma = 0.5 on two Tickers (rewards 1, 10, 100, 1000 from steps 0..3), 4 vector
    steps: env 0 terminates after 2 steps (twice), env 1 is truncated after 4."""
    g = 0.5
    cfg = _config(
        env_id="daac_test/VecTicker-v0",
        num_envs=2,
        max_episode_steps=4,
        max_env_steps=8,
        gamma=g,
        n_step=3,
    )
    result = train(cfg, tmp_path, progress=False)
    assert result.updates == 0 and result.env_steps == 8
    _, arrays, meta = load_training_state(tmp_path / "state")
    assert meta["replay"]["size"] == 8 and not arrays["nstep.count"].any()  # all released
    # (s = (k, flag), R, s', d, discount) in release order: oldest window first, then env.
    expected = [
        # vector step 1, env 0 terminates inside its window: d = 1, no bootstrap.
        ((0, 1), 1 + g * 10, (2, 1), 1, g**2),
        ((1, 1), 10, (2, 1), 1, g),
        # vector step 2, env 1's first full window, bootstrapped from s_3 with g**3.
        ((0, 0), 1 + g * 10 + g**2 * 100, (3, 0), 0, g**3),
        # vector step 3, env 1 truncated: every window bootstraps from the final obs (4, 0).
        ((1, 0), 10 + g * 100 + g**2 * 1000, (4, 0), 0, g**3),
        ((0, 1), 1 + g * 10, (2, 1), 1, g**2),  # env 0's second episode terminates
        ((2, 0), 100 + g * 1000, (4, 0), 0, g**2),
        ((1, 1), 10, (2, 1), 1, g),
        ((3, 0), 1000, (4, 0), 0, g),
    ]
    f32 = np.float32
    assert arrays["replay.obs"].tolist() == [list(map(f32, e[0])) for e in expected]
    assert arrays["replay.rewards"].tolist() == [f32(e[1]) for e in expected]
    assert arrays["replay.next_obs"].tolist() == [list(map(f32, e[2])) for e in expected]
    assert arrays["replay.terminated"].tolist() == [f32(e[3]) for e in expected]
    assert arrays["replay.discount"].tolist() == [f32(e[4]) for e in expected]

    batch = Batch(
        obs=np.array(arrays["replay.obs"]),
        actions=np.array(arrays["replay.actions"]),
        rewards=np.array(arrays["replay.rewards"]),
        next_obs=np.array(arrays["replay.next_obs"]),
        terminated=np.array(arrays["replay.terminated"]),
        discount=np.array(arrays["replay.discount"]),
    )
    # target = R + g**m (1 - d) max_a Q(s_{t+m}, a), with max_a Q(s) = 2k.
    assert td_targets(batch, _DoubledQ()).tolist() == [
        6, 10, 31 + g**3 * 2 * 3, 310 + g**3 * 2 * 4, 6, 600 + g**2 * 2 * 4, 10, 1000 + g * 2 * 4,
    ]  # fmt: skip
    # Double DQN: the online net picks the action, the target net values it: Q(s', 0) = k.
    assert td_targets(batch, _DoubledQ(), online=_FlippedQ()).tolist() == [
        6, 10, 31 + g**3 * 3, 310 + g**3 * 4, 6, 600 + g**2 * 4, 10, 1000 + g * 4,
    ]  # fmt: skip


def test_one_step_stores_plain_transitions(tmp_path: Path) -> None:
    """n_step = 1 stores every transition as it comes, discount gamma (eq. 7 as written)."""
    cfg = _config(env_id="daac_test/VecTicker-v0", num_envs=2, max_episode_steps=4, max_env_steps=8)
    train(cfg, tmp_path, progress=False)
    _, arrays, _ = load_training_state(tmp_path / "state")
    assert arrays["replay.rewards"].tolist() == [1, 1, 10, 10, 1, 100, 10, 1000]
    assert np.array_equal(arrays["replay.discount"], np.full(8, cfg.gamma, np.float32))
    assert not arrays["nstep.count"].any()


def test_n_step_is_validated() -> None:
    for bad in (0, -2):
        with pytest.raises(DaacInputError, match="n_step"):
            DQNConfig(n_step=bad)
        with pytest.raises(DaacInputError, match="n_step"):
            config_from_dict({"n_step": bad})
    with pytest.raises(DaacInputError, match="n_step"):
        config_from_dict({"n_step": 2.5})
    with pytest.raises(DaacInputError, match="n_step"):
        DQNConfig(n_step=1.5)  # type: ignore[arg-type]
    with pytest.raises(DaacInputError, match="n_step"):  # an episode end would overflow it
        DQNConfig(num_envs=4, buffer_size=64, batch_size=32, n_step=17)
    assert DQNConfig().n_step == 1 and config_from_dict({"n_step": 3}).n_step == 3


def test_n_step_cannot_change_on_resume(tmp_path: Path) -> None:
    cfg = _config(total_episodes=10)
    train(cfg, tmp_path, progress=False)
    with pytest.raises(DaacInputError, match="n_step"):
        train(dataclasses.replace(cfg, n_step=3), tmp_path, resume=True, progress=False)


# -- determinism and resume ------------------------------------------------------------------


def test_same_seed_same_weights_and_logs(tmp_path: Path) -> None:
    cfg = _config(total_episodes=60)
    train(cfg, tmp_path / "a", progress=False)
    train(cfg, tmp_path / "b", progress=False)
    train(dataclasses.replace(cfg, seed=4), tmp_path / "c", progress=False)
    wa, wb, wc = (_weights(tmp_path / x) for x in "abc")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    drop = ("wall_time",)
    assert _rows(tmp_path / "a" / "episodes.csv", drop) == _rows(
        tmp_path / "b" / "episodes.csv", drop
    )


class _Kill(Exception):
    pass


@pytest.mark.parametrize(
    ("env_id", "network", "n_step", "episodes"),
    [
        ("daac_test/Corridor-v0", MLP, 1, 120),
        ("daac_test/VecCorridor-v0", NAV, 1, 120),
        # 3-step returns learn faster: shorter episodes, so more of them for > 300 updates.
        ("daac_test/Corridor-v0", MLP, 3, 200),
        ("daac_test/VecCorridor-v0", NAV, 3, 200),
    ],
    ids=["box-sync", "dict-vector-entry-point", "box-sync-3step", "dict-vector-entry-point-3step"],
)
def test_resume_equals_straight_run(
    tmp_path: Path, env_id: str, network: dict, n_step: int, episodes: int
) -> None:
    kwargs = {"dict_obs": True} if network["kind"] == "nav" else {}
    cfg = _config(
        env_id=env_id,
        env_kwargs=kwargs,
        network=network,
        total_episodes=episodes,
        checkpoint_every_updates=100,
        n_step=n_step,
    )
    straight = train(cfg, tmp_path / "straight", progress=False)
    assert straight.updates > 300

    seen: list[TrainProgress] = []

    def kill(p: TrainProgress) -> None:
        seen.append(p)
        if p.updates >= 237:  # between checkpoints (200 and 300): later rows must be dropped
            raise _Kill

    run = tmp_path / "killed"
    with pytest.raises(_Kill):
        train(cfg, run, progress=False, callback=kill)
    assert any(p.checkpointed for p in seen)
    _, arrays, meta = load_training_state(run / "state")
    assert meta["counters"]["updates"] == 200
    if n_step > 1:  # the checkpoint caught episodes mid-window: the resume must restore them
        assert arrays["nstep.count"].any() and meta["nstep"]["n"] == n_step
    rows_before = len(_rows(run / "episodes.csv", ()))
    assert rows_before > meta["counters"]["episodes"]  # the kill left rows past the checkpoint

    resumed = train(cfg, run, resume=True, progress=False)
    assert (resumed.episodes, resumed.env_steps, resumed.updates) == (
        straight.episodes,
        straight.env_steps,
        straight.updates,
    )
    ws, wr = _weights(tmp_path / "straight"), _weights(run)
    assert all(torch.equal(ws[k], wr[k]) for k in ws)
    drop = ("wall_time",)
    ep_s = _rows(tmp_path / "straight" / "episodes.csv", drop)
    ep_r = _rows(run / "episodes.csv", drop)
    assert ep_s == ep_r
    assert [int(r["episode"]) for r in ep_r] == list(range(1, straight.episodes + 1))
    drop = ("updates_per_s", "env_steps_per_s")
    assert _rows(tmp_path / "straight" / "updates.csv", drop) == _rows(run / "updates.csv", drop)
    assert json.loads((run / "config.json").read_text())["resumes"][0]["at_updates"] == 200


def test_resume_guards(tmp_path: Path) -> None:
    cfg = _config(total_episodes=20)
    with pytest.raises(DaacInputError, match="nothing to resume"):
        train(cfg, tmp_path, resume=True, progress=False)
    train(cfg, tmp_path, progress=False)
    with pytest.raises(DaacInputError, match="already holds a run"):
        train(cfg, tmp_path, progress=False)
    with pytest.raises(DaacInputError, match="learning_rate"):
        train(dataclasses.replace(cfg, learning_rate=0.1), tmp_path, resume=True, progress=False)
    more = train(dataclasses.replace(cfg, total_episodes=30), tmp_path, resume=True, progress=False)
    assert more.episodes == 30
    assert len(_rows(tmp_path / "episodes.csv", ())) == 30


# -- files and outputs -------------------------------------------------------------------------


def test_run_files_and_final_checkpoint(tmp_path: Path) -> None:
    result = train(_config(total_episodes=30), tmp_path, progress=True, max_updates=60)
    assert result.stopped_by == "max_updates" and result.updates == 60
    assert result.updates_per_s > 0 and result.env_steps_per_s > 0
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["config"]["env_id"] == "daac_test/Corridor-v0"
    assert set(cfg["versions"]) == {"python", "torch", "numpy", "gymnasium"}
    assert "git_commit" in cfg
    assert next(csv.reader((tmp_path / "episodes.csv").open())) == [
        "episode", "env_steps", "return", "length", "epsilon", "wall_time", "outcome",
    ]  # fmt: skip
    assert next(csv.reader((tmp_path / "updates.csv").open())) == [
        "update", "loss", "mean_q", "updates_per_s", "env_steps_per_s",
    ]  # fmt: skip
    assert any((tmp_path / "tb").iterdir())
    _, meta = load_checkpoint(result.model_dir, expect_kind="mlp")
    assert meta["metrics"]["updates"] == 60
    assert meta["config"]["seed"] == 3
    assert meta["actions"] == [0, 1]
    assert json.loads((tmp_path / "result.json").read_text())["updates"] == 60
    assert not list(tmp_path.rglob("*.tmp"))


def test_cartpole_sync_fallback(tmp_path: Path) -> None:
    # CartPole-v1's own vector env autoresets NEXT_STEP, so "auto" must pick sync + SAME_STEP.
    cfg = _config(env_id="CartPole-v1", network={"kind": "mlp"}, max_env_steps=400)
    result = train(cfg, tmp_path, progress=False)
    assert result.stopped_by == "max_env_steps" and result.updates > 0
    with pytest.raises(DaacInputError, match="autoreset mode"):
        train(
            dataclasses.replace(cfg, vectorization="vector_entry_point"),
            tmp_path / "x",
            progress=False,
        )


def test_network_must_fit_the_env(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match=r"goal network needs a \(2,\) observation"):
        train(_config(network={"kind": "goal"}, env_id="CartPole-v1"), tmp_path, progress=False)


# -- learning ------------------------------------------------------------------------------------


def _learn_corridor(tmp_path: Path, n_step: int = 1) -> list[float]:
    """Train on a length-10 corridor, check that it learned, return the episode returns."""
    length = 10
    cfg = _config(
        total_episodes=300,
        env_kwargs={"length": length},
        max_episode_steps=30,
        learning_rate=3e-4,
        network={**MLP, "obs_scale": float(length)},
        n_step=n_step,
    )
    result = train(cfg, tmp_path, progress=False)
    returns = [float(r["return"]) for r in _rows(tmp_path / "episodes.csv", ())]
    assert np.mean(returns[:20]) < 0.0  # random walk: mostly timeouts at -0.3
    assert np.mean(returns[-30:]) > 0.75, result  # optimum 1 - 0.01 * 9 = 0.91
    model, _ = load_checkpoint(result.model_dir)
    env = Corridor(length=length)
    env.x = 0
    done, steps = False, 0
    while not done and steps < 3 * length:
        with torch.inference_mode():
            a = int(model(torch.as_tensor(env._obs())).argmax())
        _, _, done, _, _ = env.step(a)
        steps += 1
    assert done and steps == length  # the greedy policy walks straight to the end
    return returns


def test_learns_the_corridor(tmp_path: Path) -> None:
    _learn_corridor(tmp_path)


def test_three_step_returns_learn_the_corridor_at_least_as_well(tmp_path: Path) -> None:
    one = _learn_corridor(tmp_path / "n1", n_step=1)
    three = _learn_corridor(tmp_path / "n3", n_step=3)  # the same checks as n = 1 ...

    def first_good(returns: list[float]) -> int:  # first episode of a 30-episode mean > 0.75
        return next(i for i in range(len(returns) - 29) if np.mean(returns[i : i + 30]) > 0.75)

    # ... and at least as good: as high a final return, reached no later.
    assert np.mean(three[-30:]) >= np.mean(one[-30:]) - 0.01
    assert first_good(three) <= first_good(one)


def test_a_layer_norm_nav_net_trains_and_its_model_json_records_it(tmp_path: Path) -> None:
    """``daac train e2e --set network.layer_norm=true``: the DQN trainer's end-to-end net."""
    cfg = _config(
        env_id="daac_test/VecCorridor-v0",
        env_kwargs={"dict_obs": True},
        network={**NAV, "layer_norm": True},
        total_episodes=40,
    )
    result = train(cfg, tmp_path, progress=False)
    assert result.updates > 0
    model, meta = load_checkpoint(result.model_dir, expect_kind="nav")
    assert meta["network"]["layer_norm"] is True
    assert meta["config"]["network"]["layer_norm"] is True
    # streams 2, one conv, goal layer, shared layer
    assert sum(isinstance(m, torch.nn.LayerNorm) for m in model.modules()) == 5
    assert all(torch.isfinite(p).all() for p in model.parameters())
