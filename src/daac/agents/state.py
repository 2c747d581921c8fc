"""Resume: the training-state checkpoint (safetensors + JSON) and putting a run back.

Every ``checkpoint_every_updates`` updates the trainer writes its full state
(model, target, Adam state, replay, n-step windows, counters, both RNG states,
every action taken so far) atomically to ``run_dir/state``. On resume the
state is loaded, the config is checked against the run's ``config.json``
(only ``RESUMABLE_CHANGES`` may differ) and the logged actions are re-run from
the recorded reset seed, which puts the deterministic envs back exactly where
they were (:func:`replay_envs`).

Tensor and array names carry a prefix per owner (``model.``, ``target.``,
``replay.``, ``nstep.``, ``obs.``); :func:`add_prefix` / :func:`strip_prefix`
are the one place that builds and reads them.
"""

from __future__ import annotations

import time
import warnings
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np
import torch
from gymnasium.vector import VectorEnv

from daac.agents import state_fields as fields
from daac.agents.checkpoint import (
    atomic_write_json,
    flatten_optimizer_state,
    load_training_state,
    model_tensors,
    read_json,
    restore_module,
    restore_optimizer,
    save_training_state,
)
from daac.agents.config import DQNConfig, config_from_dict
from daac.agents.networks import DuelingNet
from daac.agents.replay import Batch, NStepAccumulator, ReplayBuffer
from daac.agents.runlog import EPISODES_CSV, UPDATES_CSV, RunLog, cut_logs, git_commit, versions
from daac.agents.seeker import WaypointSeeker
from daac.errors import DaacInputError

STATE_DIR = "state"
# Config fields a resumed run may change (they do not alter what was already learned).
RESUMABLE_CHANGES = frozenset(
    {
        "total_episodes",
        "max_env_steps",
        "checkpoint_every_updates",
        "log_every_updates",
        "torch_threads",
    }
)

V = TypeVar("V")


def add_prefix(prefix: str, items: Mapping[str, V]) -> dict[str, V]:
    """``{"w": x}`` -> ``{"prefix.w": x}``: names of one owner inside a shared state file."""
    return {f"{prefix}.{k}": v for k, v in items.items()}


def strip_prefix(prefix: str, items: Mapping[str, V]) -> dict[str, V]:
    """The entries named ``prefix.*``, with the prefix taken off (inverse of :func:`add_prefix`)."""
    head = f"{prefix}."
    return {k[len(head) :]: v for k, v in items.items() if k.startswith(head)}


def obs_arrays(obs: Any, prefix: str) -> dict[str, np.ndarray]:
    """A batched observation (array or dict of arrays) as named float32 arrays."""
    if isinstance(obs, Mapping):
        return add_prefix(prefix, {k: np.asarray(v, dtype=np.float32) for k, v in obs.items()})
    return {prefix: np.asarray(obs, dtype=np.float32)}


def obs_equal(a: Any, b: Any) -> bool:
    """Two batched observations are the same (arrays or dicts of arrays)."""
    if isinstance(a, Mapping):
        return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32))


class ActionLog:
    """Every action taken, (vector steps, N), in a growing array (for env replay on resume)."""

    def __init__(self, num_envs: int, num_actions: int) -> None:
        self.dtype = np.uint8 if num_actions <= 256 else np.int32
        self.data = np.zeros((1024, num_envs), dtype=self.dtype)
        self.n = 0

    def _reserve(self, rows: int) -> None:
        if self.n + rows > len(self.data):
            grown = np.zeros(
                (max(2 * len(self.data), self.n + rows), self.data.shape[1]), self.dtype
            )
            grown[: self.n] = self.data[: self.n]
            self.data = grown

    def append(self, actions: np.ndarray) -> None:
        self._reserve(1)
        self.data[self.n] = actions
        self.n += 1

    def extend(self, rows: np.ndarray) -> None:
        self._reserve(len(rows))
        self.data[self.n : self.n + len(rows)] = rows
        self.n += len(rows)

    def array(self) -> np.ndarray:
        return self.data[: self.n].copy()


class Stateful(Protocol):
    """Something with numpy ``state_dict()`` / ``load_state_dict()`` (replay, n-step windows)."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...


# -- the run directory ----------------------------------------------------------------------


def check_run_dir(run_dir: Path, resume: bool) -> None:
    """A fresh run needs an empty run_dir; a resumed one needs a training state in it.

    Raises:
        DaacInputError: the directory does not fit ``resume``.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    state_json = run_dir / STATE_DIR / "state.json"
    if resume and not state_json.exists():
        raise DaacInputError(
            "nothing to resume: no training state",
            file=state_json,
            hint="start the run without resume",
        )
    if not resume and (state_json.exists() or (run_dir / "episodes.csv").exists()):
        raise DaacInputError(
            "run directory already holds a run",
            file=run_dir,
            hint="continue it with `daac train SKILL --run-dir DIR --resume` (Python: resume=True),"
            " or choose a new directory",
        )


def check_resumable(config: DQNConfig, run_dir: Path) -> dict[str, Any]:
    """The run's saved config.json, after checking ``config`` may continue it.

    Raises:
        DaacInputError: a field outside ``RESUMABLE_CHANGES`` differs.
    """
    cfg_path = run_dir / "config.json"
    saved = read_json(cfg_path, what="run config")
    old = config_from_dict(saved.get("config", {}), file=cfg_path).to_dict()
    changed = sorted(
        k for k, v in config.to_dict().items() if old[k] != v and k not in RESUMABLE_CHANGES
    )
    if changed:
        raise DaacInputError(
            f"config differs from the run being resumed in {', '.join(changed)}",
            file=cfg_path,
            hint="only " + ", ".join(sorted(RESUMABLE_CHANGES)) + " may change on resume",
        )
    return saved


# -- saving and loading ---------------------------------------------------------------------


def save_state(
    state_dir: Path,
    *,
    tag: str,
    modules: Mapping[str, torch.nn.Module],
    optimizer: torch.optim.Optimizer,
    stores: Mapping[str, Stateful],
    arrays: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
) -> None:
    """One atomic training-state checkpoint.

    ``modules`` (e.g. model, target) and ``stores`` (replay, nstep) are saved
    under their names as prefixes; the optimizer state, the torch RNG state,
    the extra ``arrays`` and the JSON ``meta`` go with them.
    """
    opt_tensors, opt_doc = flatten_optimizer_state(optimizer.state_dict())
    tensors: dict[str, torch.Tensor] = {}
    for name, module in modules.items():
        tensors.update(add_prefix(name, model_tensors(module)))
    tensors.update(opt_tensors)
    tensors["rng.torch"] = torch.get_rng_state()
    all_arrays: dict[str, np.ndarray] = {}
    doc: dict[str, Any] = dict(meta)
    for name, store in stores.items():
        state = store.state_dict()
        all_arrays.update(add_prefix(name, state["arrays"]))
        doc[name] = state["scalars"]
    all_arrays.update(arrays)
    doc["optimizer"] = opt_doc
    save_training_state(state_dir, tag=tag, tensors=tensors, arrays=all_arrays, meta=doc)


@dataclass(frozen=True)
class LoadedState:
    """A training-state checkpoint as read back: tensors, arrays and the JSON meta."""

    state_dir: Path
    tensors: dict[str, torch.Tensor]
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]

    @classmethod
    def read(cls, state_dir: Path) -> LoadedState:
        tensors, arrays, meta = load_training_state(state_dir)
        return cls(state_dir, tensors, arrays, meta)

    def restore(
        self,
        modules: Mapping[str, torch.nn.Module],
        optimizer: torch.optim.Optimizer,
        stores: Mapping[str, Stateful],
        optional: frozenset[str] = frozenset(),
    ) -> None:
        """Load modules, optimizer and stores (a store in ``optional`` may be absent);
        then the torch RNG state.

        Raises:
            DaacInputError: the state does not fit (shapes, missing parts).
        """
        file = self.state_dir / str(self.meta["tensors"]["file"])  # checked by read()
        for name, module in modules.items():
            restore_module(module, self.tensors, name, file)
        if "optimizer" not in self.meta:
            raise self.misfit(KeyError("optimizer"))
        meta_file = self.state_dir / "state.json"
        restore_optimizer(optimizer, self.tensors, self.meta["optimizer"], file, meta_file)
        try:
            for name, store in stores.items():
                arrays = strip_prefix(name, self.arrays)
                if not arrays and name in optional:
                    continue
                store.load_state_dict({"arrays": arrays, "scalars": self.meta[name]})
        except (RuntimeError, KeyError, ValueError, TypeError) as exc:
            raise self.misfit(exc) from None
        if "rng.torch" not in self.tensors:
            raise self.misfit("tensor 'rng.torch' is missing")
        try:
            torch.set_rng_state(self.tensors["rng.torch"])
        except (RuntimeError, TypeError) as exc:  # not a ByteTensor, another size
            raise self.misfit(f"tensor 'rng.torch': {exc}") from None

    def array(self, name: str, shape: tuple[int | None, ...] | None, kinds: str) -> np.ndarray:
        """The saved array ``name``, of ``shape`` (None: any size there) and a dtype kind in
        ``kinds`` ("f" float, "iu" integer): a missing or mis-shaped one was a KeyError or
        numpy's broadcast error from inside the resume.

        Raises:
            DaacInputError: naming state.json and the array.
        """
        value = self.arrays.get(name)
        if not isinstance(value, np.ndarray):
            raise self.misfit(f"array {name!r} is missing")
        if shape is not None and (
            value.ndim != len(shape)
            or any(w is not None and w != g for w, g in zip(shape, value.shape, strict=True))
        ):
            want = "(" + ", ".join("N" if w is None else str(w) for w in shape)
            want += ",)" if len(shape) == 1 else ")"
            raise self.misfit(f"array {name!r} has shape {value.shape}, expected {want}")
        if value.dtype.kind not in kinds:
            raise self.misfit(f"array {name!r} has dtype {value.dtype}")
        return value

    def misfit(self, exc: BaseException | str) -> DaacInputError:
        """The error for a state that does not fit this run."""
        return fields.misfit(exc, self.state_dir / "state.json")

    def obs(self, is_dict: bool) -> Any:
        """The observation the envs showed at the checkpoint."""
        if is_dict:
            saved = strip_prefix("obs", self.arrays)
            if not saved:
                raise self.misfit("array 'obs.*' is missing")
            return saved
        return self.array("obs", None, "f")


def replay_envs(envs: VectorEnv, reset_seed: int, log: np.ndarray, saved_obs: Any) -> Any | None:
    """Bring the envs back to the checkpointed state by re-running the logged actions.

    Environments are deterministic given the reset seed and the actions, so
    this restores their exact state (pose, goal, RNG) without any env support
    for saving state. Returns the observation, or None if it differs from the
    saved one (e.g. the env code changed).
    """
    obs, _ = envs.reset(seed=reset_seed)
    for actions in log:
        obs, *_ = envs.step(actions)
    return obs if obs_equal(obs, saved_obs) else None


# -- the resume half of the trainer ---------------------------------------------------------

# Counters saved in the training state (and restored as ints on resume).
INT_COUNTERS = (
    "env_steps", "vector_steps", "episodes", "updates", "update_credit", "update_rows",
    "since_log", "next_checkpoint",
)  # fmt: skip


class ResumableRun:
    """The resume half of :class:`daac.agents.dqn._Trainer`: config.json, the training-state
    checkpoint and putting a run back where it was. The attributes are the trainer's."""

    config: DQNConfig
    run_dir: Path
    state_dir: Path
    envs: VectorEnv
    spec: dict[str, Any]
    num_envs: int
    num_actions: int
    model: DuelingNet
    target: DuelingNet
    optimizer: torch.optim.Optimizer
    buffer: ReplayBuffer
    nstep: NStepAccumulator
    rng: np.random.Generator
    reset_seed: int
    obs: Any
    obs_is_dict: bool
    seeker: WaypointSeeker | None
    pose: np.ndarray
    action_log: ActionLog
    ep_return: np.ndarray
    ep_length: np.ndarray
    recent: deque[float]
    recent_outcomes: deque[str]
    episodes: int
    updates: int
    vector_steps: int
    env_steps: int
    update_rows: int
    loss_sum: float
    q_sum: float
    wall_before: float
    session_start: float
    log: RunLog | None

    def _store(self, transitions: Batch) -> None:
        raise NotImplementedError  # the trainer's: n-step output -> replay

    def _start_seeker(self, infos: Mapping[str, Any]) -> None:
        raise NotImplementedError  # the trainer's: waypoints for fresh episodes

    def _stored_obs(self, obs: Any, known: np.ndarray | None) -> Any:
        raise NotImplementedError  # the trainer's: an env observation as the replay holds it

    def _write_config_json(self, resumes: list[Any]) -> None:
        atomic_write_json(
            self.run_dir / "config.json",
            {
                "config": self.config.to_dict(),
                "network_spec": self.spec,
                "versions": versions(),
                "git_commit": git_commit(),
                "resumes": resumes,
            },
        )

    # -- resume -----------------------------------------------------------------------
    def _resume(self) -> None:
        """Restore model, target, optimizer, replay, RNGs, counters, envs and logs."""
        saved = check_resumable(self.config, self.run_dir)
        state = LoadedState.read(self.state_dir)
        meta = state.meta
        # the JSON fields first: a hand-edited state.json fails before anything is loaded
        file = self.state_dir / "state.json"
        fields.restore_rng(self.rng, meta.get("numpy_rng"), file)
        self.reset_seed = fields.whole(meta, "reset_seed", file)
        c = fields.section(meta, "counters", file)
        for key, value in fields.wholes(c, INT_COUNTERS, file, "counters.").items():
            setattr(self, key, value)
        self.loss_sum = fields.real(c, "loss_sum", file, prefix="counters.", null_is_nan=True)
        self.q_sum = fields.real(c, "q_sum", file, prefix="counters.", null_is_nan=True)
        self.wall_before = fields.real(c, "wall_time", file, prefix="counters.", lo=0.0)
        outcomes = fields.strings(c, "recent_outcomes", file, prefix="counters.")
        self.recent_outcomes = deque(outcomes, maxlen=100)
        # states saved before n_step existed hold no n-step windows: they are 1-step
        state.restore(
            {"model": self.model, "target": self.target},
            self.optimizer,
            {"replay": self.buffer, "nstep": self.nstep},
            optional=frozenset({"nstep"}) if self.config.n_step == 1 else frozenset(),
        )
        self._check_saved_actions(state)
        n = self.num_envs
        self.ep_return = state.array("ep_return", (n,), "f").astype(np.float64)
        self.ep_length = state.array("ep_length", (n,), "iu").astype(np.int64)
        self.recent = deque((float(x) for x in state.array("recent", (None,), "f")), maxlen=100)
        if self.seeker is not None:
            waypoints = state.array("seek.waypoints", None, "f")
            self.seeker.waypoints = waypoints.astype(np.float64)
            self.pose = state.array("seek.pose", None, "f").astype(np.float64)
        log = state.array("action_log", (None, n), "iu").astype(np.int64)
        self.action_log.extend(log)
        saved_obs = state.obs(self.obs_is_dict)
        obs = replay_envs(self.envs, self.reset_seed, log, saved_obs)
        self.obs = obs if obs is not None else self._abandon_episodes(len(log), saved_obs)
        kept = cut_logs(self.run_dir, {EPISODES_CSV: self.episodes, UPDATES_CSV: self.update_rows})
        n_ep, n_up = kept[EPISODES_CSV], kept[UPDATES_CSV]
        if n_ep != self.episodes or n_up != self.update_rows:
            warnings.warn(
                f"{self.run_dir}: CSV logs hold fewer rows than the checkpoint counted "
                f"(episodes {n_ep}/{self.episodes}, updates {n_up}/{self.update_rows})",
                stacklevel=2,
            )
        resumes = list(saved.get("resumes", []))
        resumes.append({"at_updates": self.updates, "at_env_steps": self.env_steps})
        self._write_config_json(resumes)

    def _check_saved_actions(self, state: LoadedState) -> None:
        """Every saved action index is one of the network's: an index beyond it (a replay
        copied from a run with more actions) was torch's 'index 11 is out of bounds' from
        inside the first update."""
        k = self.model.num_actions
        size = self.buffer.size
        for name, acts in (
            ("replay.actions", self.buffer.actions[:size]),
            ("nstep.actions", self.nstep.actions),
            ("action_log", state.array("action_log", (None, self.num_envs), "iu")),
        ):
            if acts.size and (int(acts.min()) < 0 or int(acts.max()) >= k):
                raise state.misfit(
                    f"array {name!r} holds action {int(acts.max())}, outside this run's "
                    f"network of {k} actions (0..{k - 1})"
                    if int(acts.max()) >= k
                    else f"array {name!r} holds action {int(acts.min())}, outside 0..{k - 1}"
                )

    def _abandon_episodes(self, replayed: int, saved_obs: Any) -> Any:
        """Env replay did not reproduce the checkpoint: end its episodes, start fresh ones."""
        warnings.warn(
            f"{self.run_dir}: replaying {replayed} logged env steps did not reproduce the "
            "checkpointed observation (did the environment change?); starting fresh episodes",
            stacklevel=3,
        )
        # the abandoned episodes end by truncation
        self._store(self.nstep.flush(self._stored_obs(saved_obs, None)))
        self.ep_return[:] = 0.0
        self.ep_length[:] = 0
        self.reset_seed = int(self.rng.integers(0, 2**31 - 1))
        self.action_log = ActionLog(self.num_envs, self.num_actions)
        obs, infos = self.envs.reset(seed=self.reset_seed)
        self._start_seeker(infos)
        return obs

    def wall_time(self) -> float:
        """Seconds of training, summed over this and earlier sessions."""
        return self.wall_before + (time.perf_counter() - self.session_start)

    def save_state(self) -> None:
        """Atomic training-state checkpoint in run_dir/state (after syncing the CSV logs)."""
        if self.log is not None:
            self.log.sync()
        arrays = obs_arrays(self.obs, "obs")
        arrays["action_log"] = self.action_log.array()
        arrays["ep_return"] = self.ep_return.copy()
        arrays["ep_length"] = self.ep_length.copy()
        arrays["recent"] = np.asarray(list(self.recent), dtype=np.float64)
        if self.seeker is not None:
            arrays["seek.waypoints"] = self.seeker.waypoints.copy()
            arrays["seek.pose"] = self.pose.copy()
        counters: dict[str, Any] = {key: getattr(self, key) for key in INT_COUNTERS}
        counters.update(
            loss_sum=self.loss_sum,
            q_sum=self.q_sum,
            wall_time=self.wall_time(),
            recent_outcomes=list(self.recent_outcomes),
        )
        save_state(
            self.state_dir,
            tag=f"u{self.updates}-s{self.vector_steps}",
            modules={"model": self.model, "target": self.target},
            optimizer=self.optimizer,
            stores={"replay": self.buffer, "nstep": self.nstep},
            arrays=arrays,
            meta={
                "counters": counters,
                "numpy_rng": self.rng.bit_generator.state,
                "reset_seed": self.reset_seed,
                "config": self.config.to_dict(),
            },
        )
