"""Replay buffer: ring order, dict observations, seeded sampling, state round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import safetensors.numpy
from hypothesis import given, settings
from hypothesis import strategies as st

from daac.agents.replay import ReplayBuffer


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
