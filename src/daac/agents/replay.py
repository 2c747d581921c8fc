"""Experience replay (sec. 2.2): a preallocated numpy ring buffer of (s, a, r, s', d).

Observations are stored as float32, either one array or a dict of arrays (for
``gymnasium.spaces.Dict`` observations). ``add_batch`` takes one row per
sub-environment of a vector env; ``sample`` draws uniformly with replacement
from the filled part using the caller's ``numpy.random.Generator`` (one RNG
path). ``state_dict`` is plain numpy arrays plus JSON-able scalars, so a resume
can store it with safetensors + JSON (no pickle).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

ObsShape = tuple[int, ...] | Mapping[str, tuple[int, ...]]
ObsArray = np.ndarray | dict[str, np.ndarray]


@dataclass(frozen=True)
class Batch:
    """A sampled minibatch; ``obs``/``next_obs`` are arrays or dicts of arrays, (B, ...)."""

    obs: ObsArray
    actions: np.ndarray  # (B,) int64
    rewards: np.ndarray  # (B,) float32
    next_obs: ObsArray
    terminated: np.ndarray  # (B,) float32, 1.0 = terminal: no bootstrap (eq. 7, d)


class ReplayBuffer:
    """Fixed-capacity FIFO of transitions; the oldest rows are overwritten first."""

    def __init__(self, capacity: int, obs_shape: ObsShape) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.is_dict = isinstance(obs_shape, Mapping)
        if isinstance(obs_shape, Mapping):
            self.obs_shape: ObsShape = {k: tuple(int(d) for d in v) for k, v in obs_shape.items()}
            self.keys: list[str] = list(self.obs_shape)
        else:
            self.obs_shape = tuple(int(d) for d in obs_shape)
            self.keys = []
        self.obs = self._alloc()
        self.next_obs = self._alloc()
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=np.float32)
        self.pos = 0  # next row to write
        self.size = 0  # rows filled

    def _alloc(self) -> ObsArray:
        if isinstance(self.obs_shape, Mapping):
            return {
                k: np.zeros((self.capacity, *s), dtype=np.float32)
                for k, s in self.obs_shape.items()
            }
        return np.zeros((self.capacity, *self.obs_shape), dtype=np.float32)

    def __len__(self) -> int:
        return self.size

    def _write(self, store: ObsArray, rows: np.ndarray, value: Any) -> None:
        if isinstance(store, dict):
            for k in self.keys:
                store[k][rows] = np.asarray(value[k], dtype=np.float32)
        else:
            store[rows] = np.asarray(value, dtype=np.float32)

    def add_batch(
        self,
        obs: Any,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: Any,
        terminated: np.ndarray,
    ) -> None:
        """Append N transitions (one per sub-env); arrays have a leading N axis.

        ``next_obs`` must be the true successor (the final obs for an episode
        that just ended, not the autoreset obs); ``terminated`` excludes
        truncation, so truncated transitions are still bootstrapped.
        """
        actions = np.asarray(actions).reshape(-1)
        n = actions.shape[0]
        if n > self.capacity:
            raise ValueError(f"batch of {n} transitions exceeds replay capacity {self.capacity}")
        rows = (self.pos + np.arange(n)) % self.capacity
        self._write(self.obs, rows, obs)
        self._write(self.next_obs, rows, next_obs)
        self.actions[rows] = actions
        self.rewards[rows] = np.asarray(rewards, dtype=np.float32).reshape(-1)
        self.terminated[rows] = np.asarray(terminated, dtype=np.float32).reshape(-1)
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def _take(self, store: ObsArray, idx: np.ndarray) -> ObsArray:
        if isinstance(store, dict):
            return {k: store[k][idx] for k in self.keys}
        return store[idx]

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return Batch(
            obs=self._take(self.obs, idx),
            actions=self.actions[idx],
            rewards=self.rewards[idx],
            next_obs=self._take(self.next_obs, idx),
            terminated=self.terminated[idx],
        )

    # -- persistence ------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """``{"arrays": {name: ndarray}, "scalars": {...}}``; only filled rows are kept."""
        n = self.size
        arrays: dict[str, np.ndarray] = {
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "terminated": self.terminated[:n].copy(),
        }
        for name, store in (("obs", self.obs), ("next_obs", self.next_obs)):
            if isinstance(store, dict):
                for k in self.keys:
                    arrays[f"{name}.{k}"] = store[k][:n].copy()
            else:
                arrays[name] = store[:n].copy()
        shape: Any = (
            {k: list(v) for k, v in self.obs_shape.items()}
            if isinstance(self.obs_shape, Mapping)
            else list(self.obs_shape)
        )
        scalars = {
            "capacity": self.capacity,
            "pos": self.pos,
            "size": self.size,
            "obs_shape": shape,
        }
        return {"arrays": arrays, "scalars": scalars}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore from :meth:`state_dict` output; capacity and obs shape must match."""
        scalars, arrays = state["scalars"], state["arrays"]
        shape = scalars["obs_shape"]
        mine: Any = (
            {k: list(v) for k, v in self.obs_shape.items()}
            if isinstance(self.obs_shape, Mapping)
            else list(self.obs_shape)
        )
        if int(scalars["capacity"]) != self.capacity or shape != mine:
            raise ValueError(
                f"replay state has capacity {scalars['capacity']} and obs shape {shape}, "
                f"this buffer {self.capacity} and {mine}"
            )
        n = int(scalars["size"])
        if not 0 <= n <= self.capacity or not 0 <= int(scalars["pos"]) < self.capacity:
            raise ValueError(f"replay state has size {n}, pos {scalars['pos']} out of range")
        self.actions[:n] = arrays["actions"]
        self.rewards[:n] = arrays["rewards"]
        self.terminated[:n] = arrays["terminated"]
        for name, store in (("obs", self.obs), ("next_obs", self.next_obs)):
            if isinstance(store, dict):
                for k in self.keys:
                    store[k][:n] = arrays[f"{name}.{k}"]
            else:
                store[:n] = arrays[name]
        self.size = n
        self.pos = int(scalars["pos"])
