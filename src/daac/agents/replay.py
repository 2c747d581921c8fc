"""Experience replay (sec. 2.2): a preallocated numpy ring buffer of (s, a, r, s', d, discount).

Observations are stored as float32, either one array or a dict of arrays (for
``gymnasium.spaces.Dict`` observations). ``add_batch`` takes one row per
sub-environment of a vector env; ``sample`` draws uniformly with replacement
from the filled part using the caller's ``numpy.random.Generator`` (one RNG
path). ``state_dict`` is plain numpy arrays plus JSON-able scalars, so a resume
can store it with safetensors + JSON (no pickle).

Each row carries the bootstrap weight ``discount`` of its TD target: ``gamma``
for a one-step transition (eq. 7), ``gamma**m`` for an ``m``-step one.
:class:`NStepAccumulator` sits in front of the buffer and turns the one-step
transitions of a vector env into n-step ones (``DQNConfig.n_step``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from daac.errors import DaacInputError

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
    discount: np.ndarray  # (B,) float32, gamma**m for an m-step return: the bootstrap weight


def _normalise_shape(obs_shape: ObsShape) -> ObsShape:
    if isinstance(obs_shape, Mapping):
        return {k: tuple(int(d) for d in v) for k, v in obs_shape.items()}
    return tuple(int(d) for d in obs_shape)


def _zeros(lead: tuple[int, ...], obs_shape: ObsShape) -> ObsArray:
    """float32 zeros of shape ``(*lead, *obs_shape)`` (a dict of them for dict observations)."""
    if isinstance(obs_shape, Mapping):
        return {k: np.zeros((*lead, *s), dtype=np.float32) for k, s in obs_shape.items()}
    return np.zeros((*lead, *obs_shape), dtype=np.float32)


ROW_EXTRA_BYTES = 8 + 3 * 4
"""Bytes of a replay row besides its two observations: the int64 action and the float32
reward, terminated flag and discount."""


def replay_bytes(capacity: int, obs_shape: ObsShape) -> int:
    """Bytes a :class:`ReplayBuffer` of ``capacity`` rows preallocates: ``obs`` and
    ``next_obs`` as float32, plus :data:`ROW_EXTRA_BYTES` a row."""
    shapes = obs_shape.values() if isinstance(obs_shape, Mapping) else [obs_shape]
    numbers = sum(math.prod(int(d) for d in s) for s in shapes)
    return int(capacity) * (2 * 4 * numbers + ROW_EXTRA_BYTES)


def memory_total(meminfo: str | Path = "/proc/meminfo") -> int | None:
    """This machine's memory in bytes (``MemTotal`` of /proc/meminfo, else ``os.sysconf``);
    None where neither tells."""
    try:
        for line in Path(meminfo).read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024  # kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:,.1f} GB"


def check_replay_fits(capacity: int, obs_shape: ObsShape, total: int | None = None) -> None:
    """Refuse a replay larger than the machine's memory (``total`` bytes; default
    :func:`memory_total`): numpy would reserve it, and paging it in could wake the OOM killer.

    Raises:
        DaacInputError: on ``buffer_size``, naming the need and the limit in GB.
    """
    limit = memory_total() if total is None else total
    need = replay_bytes(capacity, obs_shape)
    if limit is None or need <= limit:
        return
    shape = dict(obs_shape) if isinstance(obs_shape, Mapping) else tuple(obs_shape)
    rows = limit // replay_bytes(1, obs_shape)
    raise DaacInputError(
        f"{capacity} rows of {shape} observations need {_gb(need)} of replay memory, more than"
        f" this machine's {_gb(limit)}",
        field="buffer_size",
        expected=f"<= {rows} rows on this machine",
        hint="the replay is preallocated, all of it at the start",
    )


def _rows_of(obs: Any, idx: Any) -> ObsArray:
    """``obs[idx]`` as float32 (per key for dict observations)."""
    if isinstance(obs, Mapping):
        return {k: np.asarray(v, dtype=np.float32)[idx] for k, v in obs.items()}
    return np.asarray(obs, dtype=np.float32)[idx]


def restore_into(store: np.ndarray, value: Any, name: str) -> None:
    """Copy a saved array into its preallocated ``store``, refusing one of another shape or
    kind (numpy would broadcast a (1, 2) slice over every row, or cast an int64 array into
    float observations and float actions into int64 indices, without a word).

    Raises:
        ValueError: naming the array (``replay.obs``), as saved; the resume names the file.
    """
    if not isinstance(value, np.ndarray):
        raise ValueError(f"array {name!r} is missing")
    if value.shape != store.shape:
        raise ValueError(
            f"array {name!r} has shape {value.shape}, expected {store.shape} (as saved)"
        )
    if value.dtype.kind != store.dtype.kind:
        raise ValueError(f"array {name!r} has dtype {value.dtype}, expected {store.dtype}")
    if value.dtype.kind == "f" and not bool(np.isfinite(value).all()):
        raise ValueError(f"array {name!r} holds NaN or infinite values")
    store[...] = value


class ReplayBuffer:
    """Fixed-capacity FIFO of transitions; the oldest rows are overwritten first.

    ``gamma`` is the discount stored for rows that ``add_batch`` gets without
    one (one-step transitions).
    """

    def __init__(self, capacity: int, obs_shape: ObsShape, *, gamma: float = 0.99) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        check_replay_fits(capacity, obs_shape)
        self.capacity = int(capacity)
        self.gamma = float(gamma)
        self.is_dict = isinstance(obs_shape, Mapping)
        self.obs_shape: ObsShape = _normalise_shape(obs_shape)
        self.keys: list[str] = list(self.obs_shape) if isinstance(self.obs_shape, Mapping) else []
        self.obs = self._alloc()
        self.next_obs = self._alloc()
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=np.float32)
        self.discount = np.zeros(self.capacity, dtype=np.float32)
        self.pos = 0  # next row to write
        self.size = 0  # rows filled

    def _alloc(self) -> ObsArray:
        return _zeros((self.capacity,), self.obs_shape)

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
        discount: np.ndarray | float | None = None,
    ) -> None:
        """Append N transitions (one per sub-env); arrays have a leading N axis.

        ``next_obs`` must be the true successor (the final obs for an episode
        that just ended, not the autoreset obs); ``terminated`` excludes
        truncation, so truncated transitions are still bootstrapped.
        ``discount`` is each row's bootstrap weight (``gamma**m`` for an m-step
        return); None stores ``self.gamma`` (one-step transitions).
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
        if discount is None:
            self.discount[rows] = self.gamma
        else:
            self.discount[rows] = np.asarray(discount, dtype=np.float32).reshape(-1)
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
            discount=self.discount[idx],
        )

    # -- persistence ------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """``{"arrays": {name: ndarray}, "scalars": {...}}``; only filled rows are kept."""
        n = self.size
        arrays: dict[str, np.ndarray] = {
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "terminated": self.terminated[:n].copy(),
            "discount": self.discount[:n].copy(),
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
        """Restore from :meth:`state_dict` output; capacity and obs shape must match.

        A state without ``discount`` (saved before n-step returns existed) holds
        one-step transitions: their discount is ``self.gamma``.
        """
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
        restore_into(self.actions[:n], arrays.get("actions"), "replay.actions")
        restore_into(self.rewards[:n], arrays.get("rewards"), "replay.rewards")
        restore_into(self.terminated[:n], arrays.get("terminated"), "replay.terminated")
        if "discount" in arrays:
            restore_into(self.discount[:n], arrays["discount"], "replay.discount")
        else:  # older states: all 1-step
            self.discount[:n] = self.gamma
        for name, store in (("obs", self.obs), ("next_obs", self.next_obs)):
            if isinstance(store, dict):
                for k in self.keys:
                    key = f"{name}.{k}"
                    restore_into(store[k][:n], arrays.get(key), f"replay.{key}")
            else:
                restore_into(store[:n], arrays.get(name), f"replay.{name}")
        self.size = n
        self.pos = int(scalars["pos"])


class NStepAccumulator:
    """Turns the one-step transitions of N lock-step sub-envs into n-step ones.

    Each env keeps a window of its last (at most n) transitions still waiting
    for their n-step return. ``push`` adds one vector step and releases the
    transitions that are now complete, ready for ``ReplayBuffer.add_batch``:

    * a full window: ``(s_t, a_t, R, s_{t+n}, d=0, gamma**n)`` with
      ``R = sum_{k<n} gamma**k r_{t+k}``;
    * every pending window of an env whose episode just ended, each of its own
      length ``m <= n``: ``(s_t, a_t, R^(m), s_{t+m}, d, gamma**m)`` where
      ``s_{t+m}`` is the true final observation; ``d = 1`` on termination (no
      bootstrap), ``d = 0`` on truncation (bootstrapped with ``gamma**m``).

    With ``n = 1`` every push releases exactly the N pushed transitions, in env
    order, with ``R = r`` and ``discount = gamma``.

    The windows share one ring of n slots: the k-th push writes slot ``k % n``
    for all envs, and env i's pending transitions are its newest ``count[i]``.
    """

    def __init__(self, n: int, gamma: float, num_envs: int, obs_shape: ObsShape) -> None:
        if n < 1 or num_envs < 1:
            raise ValueError(f"need n >= 1 and num_envs >= 1, got n={n}, num_envs={num_envs}")
        self.n, self.gamma, self.num_envs = int(n), float(gamma), int(num_envs)
        self.obs_shape = _normalise_shape(obs_shape)
        self.obs = _zeros((self.n, self.num_envs), self.obs_shape)
        self.actions = np.zeros((self.n, self.num_envs), dtype=np.int64)
        self.rewards = np.zeros((self.n, self.num_envs), dtype=np.float64)
        self.count = np.zeros(self.num_envs, dtype=np.int64)  # pending transitions per env
        self.steps = 0  # pushes so far; the next one writes slot steps % n
        # discounts[m] = gamma**m as stored in the replay (float32).
        self.discounts = np.asarray([self.gamma**m for m in range(self.n + 1)], np.float32)

    def pending(self) -> int:
        """Transitions held back, waiting for their n-step return."""
        return int(self.count.sum())

    def push(
        self,
        obs: Any,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: Any,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> Batch:
        """Add one step of every sub-env; return the transitions it completes.

        ``next_obs`` is the true successor of each env (the final observation
        where an episode ended, see ``dqn.real_next_obs``). Rows come out
        oldest first, then by env index.
        """
        slot = self.steps % self.n
        if isinstance(self.obs, dict):
            for k, store in self.obs.items():
                store[slot] = np.asarray(obs[k], dtype=np.float32)
        else:
            self.obs[slot] = np.asarray(obs, dtype=np.float32)
        self.actions[slot] = np.asarray(actions).reshape(-1)
        self.rewards[slot] = np.asarray(rewards, dtype=np.float64).reshape(-1)
        self.steps += 1
        self.count += 1
        terminated = np.asarray(terminated, dtype=bool).reshape(-1)
        done = terminated | np.asarray(truncated, dtype=bool).reshape(-1)
        # emit[j, i]: release env i's window of length m = n - j (ending at this step).
        length = np.arange(self.n, 0, -1)[:, None]
        emit = ((length <= self.count) & done) | ((length == self.n) & (self.count == self.n))
        out = self._release(emit, next_obs, terminated)
        self.count = np.where(done, 0, np.minimum(self.count, self.n - 1))
        return out

    def flush(self, next_obs: Any) -> Batch:
        """Release every pending window as truncated, bootstrapping from ``next_obs``.

        For episodes abandoned mid-way (the envs restart): ``next_obs`` is each
        env's current observation.
        """
        length = np.arange(self.n, 0, -1)[:, None]
        out = self._release(length <= self.count, next_obs, np.zeros(self.num_envs, dtype=bool))
        self.count[:] = 0
        return out

    def _window_returns(self) -> np.ndarray:
        """(n, N): row m-1 is each env's discounted return over its last m rewards.

        ``R^(1) = r_t`` and ``R^(m) = r_{t-m+1} + gamma R^(m-1)`` (rows past an
        env's ``count`` mix in stale slots and are never released).
        """
        out = np.empty((self.n, self.num_envs), dtype=np.float64)
        ret = self.rewards[(self.steps - 1) % self.n]
        out[0] = ret
        for m in range(2, self.n + 1):
            ret = self.rewards[(self.steps - m) % self.n] + self.gamma * ret
            out[m - 1] = ret
        return out

    def _release(self, emit: np.ndarray, next_obs: Any, terminated: np.ndarray) -> Batch:
        rows, env = np.nonzero(emit)
        length = self.n - rows
        start = (self.steps - length) % self.n  # ring slot of s_t
        obs: ObsArray = (
            {k: v[start, env] for k, v in self.obs.items()}
            if isinstance(self.obs, dict)
            else self.obs[start, env]
        )
        return Batch(
            obs=obs,
            actions=self.actions[start, env],
            rewards=self._window_returns()[length - 1, env].astype(np.float32),
            next_obs=_rows_of(next_obs, env),
            terminated=terminated[env].astype(np.float32),
            discount=self.discounts[length],
        )

    # -- persistence ------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """``{"arrays": {name: ndarray}, "scalars": {...}}`` (the whole ring)."""
        arrays: dict[str, np.ndarray] = {
            "actions": self.actions.copy(),
            "rewards": self.rewards.copy(),
            "count": self.count.copy(),
        }
        if isinstance(self.obs, dict):
            arrays.update({f"obs.{k}": v.copy() for k, v in self.obs.items()})
        else:
            arrays["obs"] = self.obs.copy()
        return {"arrays": arrays, "scalars": {"n": self.n, "steps": self.steps}}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore from :meth:`state_dict` output; n, N and the obs shape must match."""
        scalars, arrays = state["scalars"], state["arrays"]
        if int(scalars["n"]) != self.n or arrays["count"].shape != (self.num_envs,):
            raise ValueError(
                f"n-step state has n={scalars['n']} for {arrays['count'].shape[0]} envs, "
                f"this accumulator n={self.n} for {self.num_envs}"
            )
        if isinstance(self.obs, dict):
            for k, store in self.obs.items():
                restore_into(store, arrays.get(f"obs.{k}"), f"nstep.obs.{k}")
        else:
            restore_into(self.obs, arrays.get("obs"), "nstep.obs")
        restore_into(self.actions, arrays.get("actions"), "nstep.actions")
        restore_into(self.rewards, arrays.get("rewards"), "nstep.rewards")
        restore_into(self.count, arrays.get("count"), "nstep.count")
        self.steps = int(scalars["steps"])
