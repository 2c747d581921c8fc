"""Replay buffer: ring order, dict observations, seeded sampling, state round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import safetensors.numpy
from hypothesis import given, settings
from hypothesis import strategies as st

from daac.agents.replay import Batch, NStepAccumulator, ReplayBuffer


def _fill(buf: ReplayBuffer, steps: int, n: int = 3) -> None:
    for t in range(steps):
        base = np.arange(n, dtype=np.float32) + 10 * t
        obs = {"scan": np.stack([base] * 4, 1), "goal": np.stack([base] * 2, 1)} if buf.is_dict \
            else np.stack([base, -base], 1)  # fmt: skip
        nxt = {k: v + 1 for k, v in obs.items()} if buf.is_dict else obs + 1
        buf.add_batch(obs, np.arange(n) % 2, base / 10, nxt, base % 2 == 0)


def test_ring_buffer_overwrites_oldest_first() -> None:
    buf = ReplayBuffer(7, (2,))
    _fill(buf, 3)  # 9 transitions into 7 slots
    assert len(buf) == 7 and buf.pos == 2
    # slots 0, 1 hold the newest rows (t=2, envs 1, 2); slot 2 the oldest kept row.
    assert buf.obs[:2, 0].tolist() == [21.0, 22.0]
    assert buf.obs[2, 0] == 2.0
    assert buf.obs.dtype == np.float32


def test_sample_is_seeded_and_consistent() -> None:
    buf = ReplayBuffer(50, (2,))
    _fill(buf, 5)
    a = buf.sample(16, np.random.default_rng(3))
    b = buf.sample(16, np.random.default_rng(3))
    assert np.array_equal(a.obs, b.obs) and np.array_equal(a.actions, b.actions)
    assert np.array_equal(a.next_obs, a.obs + 1)  # rows stay aligned
    assert np.array_equal(a.rewards, a.obs[:, 0] / 10)
    assert a.terminated.dtype == np.float32


def test_dict_observations() -> None:
    buf = ReplayBuffer(20, {"scan": (4,), "goal": (2,)})
    _fill(buf, 4)
    s = buf.sample(8, np.random.default_rng(0))
    assert s.obs["scan"].shape == (8, 4) and s.next_obs["goal"].shape == (8, 2)
    assert np.array_equal(s.next_obs["scan"], s.obs["scan"] + 1)


@pytest.mark.parametrize("shape", [(2,), {"scan": (4,), "goal": (2,)}])
def test_state_round_trip_through_safetensors_and_json(shape: object) -> None:
    buf = ReplayBuffer(10, shape)  # type: ignore[arg-type]
    _fill(buf, 5)
    state = buf.state_dict()
    raw = safetensors.numpy.save(state["arrays"])
    scalars = json.loads(json.dumps(state["scalars"]))
    twin = ReplayBuffer(10, shape)  # type: ignore[arg-type]
    twin.load_state_dict({"arrays": safetensors.numpy.load(raw), "scalars": scalars})
    assert (twin.pos, twin.size) == (buf.pos, buf.size)
    x = buf.sample(32, np.random.default_rng(1))
    y = twin.sample(32, np.random.default_rng(1))
    for field in ("actions", "rewards", "terminated"):
        assert np.array_equal(getattr(x, field), getattr(y, field))
    if buf.is_dict:
        assert all(np.array_equal(x.obs[k], y.obs[k]) for k in x.obs)  # type: ignore[index]
    else:
        assert np.array_equal(x.obs, y.obs)


def test_load_rejects_a_different_buffer() -> None:
    buf = ReplayBuffer(10, (2,))
    _fill(buf, 1)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(11, (2,)).load_state_dict(buf.state_dict())


def test_errors() -> None:
    with pytest.raises(ValueError):
        ReplayBuffer(0, (2,))
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(3, (2,)).sample(1, np.random.default_rng(0))


@settings(max_examples=40, deadline=None)
@given(
    capacity=st.integers(1, 12),
    batches=st.lists(st.integers(1, 5), min_size=1, max_size=12),
)
def test_buffer_holds_the_latest_transitions(capacity: int, batches: list[int]) -> None:
    batches = [min(b, capacity) for b in batches]
    buf = ReplayBuffer(capacity, (1,))
    seen: list[float] = []
    for b in batches:
        values = np.arange(len(seen), len(seen) + b, dtype=np.float32)
        buf.add_batch(values[:, None], np.zeros(b), values, values[:, None], np.zeros(b))
        seen += values.tolist()
    kept = seen[-capacity:]
    assert len(buf) == len(kept)
    assert sorted(buf.obs[: len(buf), 0].tolist()) == kept
    assert np.array_equal(buf.obs[: len(buf), 0], buf.rewards[: len(buf)])


# -- per-transition discount -------------------------------------------------------------------


def test_discount_defaults_to_gamma_and_survives_a_round_trip() -> None:
    buf = ReplayBuffer(10, (1,), gamma=0.9)
    x = np.arange(3, dtype=np.float32)[:, None]
    buf.add_batch(x, np.zeros(3), np.ones(3), x + 1, np.zeros(3))
    buf.add_batch(x, np.zeros(3), np.ones(3), x + 1, np.zeros(3), np.float32([0.5, 0.25, 1.0]))
    assert buf.discount[:6].tolist() == [np.float32(0.9)] * 3 + [0.5, 0.25, 1.0]
    assert buf.sample(4, np.random.default_rng(0)).discount.dtype == np.float32
    twin = ReplayBuffer(10, (1,), gamma=0.9)
    twin.load_state_dict(buf.state_dict())
    assert np.array_equal(twin.discount, buf.discount)
    # A state saved before the discount field existed holds one-step rows: discount = gamma.
    old = buf.state_dict()
    del old["arrays"]["discount"]
    legacy = ReplayBuffer(10, (1,), gamma=0.9)
    legacy.load_state_dict(old)
    assert np.array_equal(legacy.discount[:6], np.full(6, 0.9, np.float32))


# -- n-step accumulator ------------------------------------------------------------------------


def _rows(t: Batch) -> list[tuple[float, int, float, float, float, float]]:
    """(s, a, R, s', d, discount) per released row, for 1-D observations."""
    obs, nxt = np.asarray(t.obs), np.asarray(t.next_obs)
    return [
        (float(obs[j, 0]), int(t.actions[j]), float(t.rewards[j]), float(nxt[j, 0]),
         float(t.terminated[j]), float(t.discount[j]))
        for j in range(len(t.actions))
    ]  # fmt: skip


def test_n_step_windows_by_hand() -> None:
    """n = 3, gamma = 0.5, two envs: env 0 terminates after 2 steps, env 1 is truncated
    after 4. Observation = step index (env 1: +100), action = step index, reward = 10**k."""
    acc = NStepAccumulator(3, 0.5, 2, (1,))
    no = np.zeros(2, dtype=bool)

    def push(k: int, term: np.ndarray = no, trunc: np.ndarray = no) -> list[tuple]:
        obs = np.float32([[k], [100 + k]])
        r = np.float64([10.0**k, 10.0**k])
        return _rows(acc.push(obs, np.array([k, k]), r, obs + 1, term, trunc))

    assert push(0) == [] and acc.pending() == 2
    # env 0 terminates inside its first window: both partial windows, d = 1, no full one.
    assert push(1, term=np.array([True, False])) == [
        (0.0, 0, 1 + 0.5 * 10, 2.0, 1.0, 0.25),
        (1.0, 1, 10.0, 2.0, 1.0, 0.5),
    ]
    assert acc.count.tolist() == [0, 2]
    # env 1's first full window: R = 1 + 0.5 * 10 + 0.25 * 100, bootstrapped with 0.5**3.
    assert push(2) == [(100.0, 0, 31.0, 103.0, 0.0, 0.125)]
    # env 1 truncated: windows of length 3, 2, 1, all bootstrapped from its final obs.
    assert push(3, trunc=np.array([False, True])) == [
        (101.0, 1, 10 + 0.5 * 100 + 0.25 * 1000, 104.0, 0.0, 0.125),
        (102.0, 2, 100 + 0.5 * 1000, 104.0, 0.0, 0.25),
        (103.0, 3, 1000.0, 104.0, 0.0, 0.5),
    ]
    assert acc.count.tolist() == [2, 0]  # env 0: steps 2 and 3 (its second episode)
    assert _rows(acc.flush(np.float32([[7], [8]]))) == [
        (2.0, 2, 100 + 0.5 * 1000, 7.0, 0.0, 0.25),
        (3.0, 3, 1000.0, 7.0, 0.0, 0.5),
    ]
    assert acc.pending() == 0


def test_flush_releases_pending_windows_as_truncated() -> None:
    acc = NStepAccumulator(3, 0.5, 2, (1,))
    obs, no = np.float32([[0], [5]]), np.zeros(2, dtype=bool)
    acc.push(obs, np.zeros(2), np.float64([1, 2]), obs + 1, no, no)
    acc.push(obs + 1, np.ones(2), np.float64([4, 8]), obs + 2, no, no)
    assert _rows(acc.flush(np.float32([[9], [19]]))) == [
        (0.0, 0, 1 + 0.5 * 4, 9.0, 0.0, 0.25),
        (5.0, 0, 2 + 0.5 * 8, 19.0, 0.0, 0.25),
        (1.0, 1, 4.0, 9.0, 0.0, 0.5),
        (6.0, 1, 8.0, 19.0, 0.0, 0.5),
    ]
    assert acc.pending() == 0 and len(acc.flush(obs).actions) == 0


def test_one_step_accumulator_passes_transitions_through() -> None:
    acc = NStepAccumulator(1, 0.99, 3, {"scan": (4,), "goal": (2,)})
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = {"scan": rng.random((3, 4)), "goal": rng.random((3, 2))}
        nxt = {"scan": rng.random((3, 4)), "goal": rng.random((3, 2))}
        a, r = rng.integers(0, 5, 3), rng.normal(size=3)
        term, trunc = rng.random(3) < 0.3, rng.random(3) < 0.3
        out = acc.push(obs, a, r, nxt, term, trunc)
        assert np.array_equal(out.actions, a)
        assert np.array_equal(out.rewards, r.astype(np.float32))
        assert np.array_equal(out.terminated, term.astype(np.float32))
        assert np.array_equal(out.discount, np.full(3, 0.99, np.float32))
        for k in obs:
            assert np.array_equal(out.obs[k], obs[k].astype(np.float32))  # type: ignore[index]
            assert np.array_equal(out.next_obs[k], nxt[k].astype(np.float32))  # type: ignore[index]
        assert acc.pending() == 0


def _reference_n_step(
    n: int, gamma: float, rewards: np.ndarray, term: np.ndarray, trunc: np.ndarray
) -> list[tuple[int, int, int, float, float, float]]:
    """Per-env lists, plainly: rows (start step, env, end step, R, d, discount)."""
    steps, num_envs = rewards.shape
    pending: list[list[int]] = [[] for _ in range(num_envs)]
    out: list[tuple[int, int, int, float, float, float]] = []
    for t in range(steps):
        ready = []
        for i in range(num_envs):
            pending[i].append(t)
            done = term[t, i] or trunc[t, i]
            starts = list(pending[i]) if done else pending[i][:1] if len(pending[i]) == n else []
            for s in starts:
                m = t + 1 - s
                ret = sum(gamma**k * rewards[s + k, i] for k in range(m))
                ready.append((s, i, t + 1, ret, float(term[t, i]), gamma**m))
            pending[i] = [] if done else [s for s in pending[i] if s not in starts]
        out += sorted(ready)
    return out


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 4),
    num_envs=st.integers(1, 3),
    steps=st.integers(1, 14),
    seed=st.integers(0, 2**16),
)
def test_n_step_matches_a_plain_reference(n: int, num_envs: int, steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    rewards = rng.normal(size=(steps, num_envs))
    term, trunc = rng.random((steps, num_envs)) < 0.2, rng.random((steps, num_envs)) < 0.15
    gamma = 0.9
    acc = NStepAccumulator(n, gamma, num_envs, (2,))
    got: list[tuple[int, int, int, float, float, float]] = []
    env_of = np.arange(num_envs, dtype=np.float32)
    for t in range(steps):
        # obs = (step, env) so every released row names its window.
        obs = np.stack([np.full(num_envs, t, np.float32), env_of], 1)
        out = acc.push(
            obs, np.full(num_envs, t), rewards[t], obs + np.float32([1, 0]), term[t], trunc[t]
        )
        nxt = np.asarray(out.next_obs)
        for j in range(len(out.actions)):
            s, i = np.asarray(out.obs)[j].astype(int)
            assert out.actions[j] == s and nxt[j, 1] == i
            got.append(
                (int(s), int(i), int(nxt[j, 0]), float(out.rewards[j]),
                 float(out.terminated[j]), float(out.discount[j]))
            )  # fmt: skip
    want = _reference_n_step(n, gamma, rewards, term, trunc)
    assert [g[:3] + g[4:5] for g in got] == [w[:3] + w[4:5] for w in want]
    np.testing.assert_allclose([g[3] for g in got], [w[3] for w in want], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose([g[5] for g in got], [w[5] for w in want], rtol=1e-7)
    assert len(got) + acc.pending() == steps * num_envs  # every transition, exactly once


def test_n_step_state_round_trip_resumes_mid_window() -> None:
    shape = {"scan": (3,), "goal": (2,)}
    rng = np.random.default_rng(1)
    script = [
        (
            {"scan": rng.random((2, 3)), "goal": rng.random((2, 2))},
            rng.integers(0, 4, 2),
            rng.normal(size=2),
            rng.random(2) < 0.2,
            rng.random(2) < 0.2,
        )
        for _ in range(12)
    ]
    a = NStepAccumulator(3, 0.9, 2, shape)
    for obs, act, r, term, trunc in script[:5]:
        a.push(obs, act, r, obs, term, trunc)
    state = a.state_dict()
    raw = safetensors.numpy.save(state["arrays"])
    b = NStepAccumulator(3, 0.9, 2, shape)
    b.load_state_dict(
        {"arrays": safetensors.numpy.load(raw), "scalars": json.loads(json.dumps(state["scalars"]))}
    )
    for obs, act, r, term, trunc in script[5:]:
        x, y = a.push(obs, act, r, obs, term, trunc), b.push(obs, act, r, obs, term, trunc)
        for f in ("actions", "rewards", "terminated", "discount"):
            assert np.array_equal(getattr(x, f), getattr(y, f))
        assert all(np.array_equal(x.obs[k], y.obs[k]) for k in shape)  # type: ignore[index]
    with pytest.raises(ValueError, match="n-step state"):
        NStepAccumulator(2, 0.9, 2, shape).load_state_dict(state)
    with pytest.raises(ValueError):
        NStepAccumulator(0, 0.9, 2, shape)
