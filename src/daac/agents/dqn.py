"""Dueling DQN training (sec. 2.2, eqs. 5-7), one readable loop over a vector env.

``train(config, run_dir)`` collects experience from ``config.num_envs``
sub-environments with epsilon-greedy actions, stores transitions in a replay
buffer and minimises the TD loss of eq. (6) against the target of eq. (7).

Vector envs must use ``AutoresetMode.SAME_STEP``: when an episode ends, the
observation returned by ``step`` is already the reset observation and the
true last observation is in ``infos["final_obs"]`` (mask ``infos["_final_obs"]``).
The stored successor is that final observation, and only ``terminated`` (not
``truncated``) stops bootstrapping, so time-limit truncation is bootstrapped.

n-step returns (``config.n_step``, default 1 = eq. 7): an
:class:`~daac.agents.replay.NStepAccumulator` in front of the replay holds each
env's last n transitions and stores ``(s_t, a_t, sum_{k<m} gamma^k r_{t+k},
s_{t+m}, d, gamma^m)`` with m = n, or the shorter windows left when an episode
ends (terminated: d = 1; truncated: bootstrapped from the final observation).
The TD target is ``R + discount * (1 - d) * max_a Q_target(s', a)``.

One RNG path: a ``numpy.random.Generator`` from ``config.seed`` draws the
torch seed, the env reset seed, the epsilon-greedy coins/actions and the
replay indices. With ``torch_threads=1`` the same seed gives the same run bit
for bit, and a resumed run equals an uninterrupted one.

Files written in ``run_dir``: ``config.json``, ``episodes.csv``,
``updates.csv``, ``tb/`` (TensorBoard), ``state/`` (resume checkpoint),
``model/`` (final model checkpoint, see :mod:`daac.agents.checkpoint`) and
``result.json``.

Resume: every ``checkpoint_every_updates`` updates the full training state
(model, target, Adam state, replay, n-step windows, counters, both RNG states,
every action taken so far) is written atomically to ``state/``. ``train(..., resume=True)``
restores it, re-runs the logged actions from the recorded reset seed to put the
(deterministic) envs back exactly where they were, cuts the CSV logs back to
the checkpointed counters and carries on; TensorBoard events past the
checkpoint are purged.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import inspect
import io
import math
import os
import platform
import subprocess
import time
import warnings
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
import torch.nn.functional as F
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode, VectorEnv

from daac.agents.checkpoint import (
    atomic_write_bytes,
    atomic_write_json,
    flatten_optimizer_state,
    load_training_state,
    model_tensors,
    read_json,
    save_checkpoint,
    save_training_state,
    unflatten_optimizer_state,
)
from daac.agents.config import DQNConfig, config_from_dict
from daac.agents.networks import DuelingNet, build_network
from daac.agents.replay import Batch, NStepAccumulator, ReplayBuffer
from daac.agents.seeker import WaypointSeeker
from daac.errors import DaacInputError
from daac.sim import constants as C

# "outcome" is the env's final_info["outcome"] (success | collision | timeout), "" if absent.
EPISODE_FIELDS = ("episode", "env_steps", "return", "length", "epsilon", "wall_time", "outcome")
UPDATE_FIELDS = ("update", "loss", "mean_q", "updates_per_s", "env_steps_per_s")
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
STATE_DIR, MODEL_DIR = "state", "model"


@dataclass(frozen=True)
class TrainResult:
    """What a finished (or stopped) training run achieved; no evaluation episodes."""

    run_dir: Path
    model_dir: Path  # final model checkpoint (run_dir/model)
    episodes: int
    env_steps: int
    updates: int
    wall_time: float  # seconds, summed over resumed sessions
    updates_per_s: float  # updates / wall_time
    env_steps_per_s: float  # env steps / wall_time
    update_time: float  # seconds spent in gradient updates (this session)
    env_time: float  # seconds spent stepping envs (this session)
    mean_return_last100: float  # NaN before the first episode ends
    stopped_by: str  # "episodes" | "max_env_steps" | "max_updates"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict."""
        d = asdict(self)
        d["run_dir"], d["model_dir"] = str(self.run_dir), str(self.model_dir)
        if not math.isfinite(d["mean_return_last100"]):
            d["mean_return_last100"] = None
        return d


@dataclass(frozen=True)
class TrainProgress:
    """Handed to ``train(..., callback=)`` after every vector step."""

    episodes: int
    env_steps: int
    updates: int
    epsilon: float
    checkpointed: bool  # a training-state checkpoint was written in this step


# -- environments ------------------------------------------------------------------------------


def _import_env_package(env_id: str) -> None:
    """Register ``daac/*`` ids (``import daac.envs``) before ``gymnasium.make_vec``."""
    if env_id.startswith("daac/"):
        importlib.import_module("daac.envs")


def _accepts_kwarg(fn: Any, name: str) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return True
    return any(p.name == name or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def _make_entry_point_env(config: DQNConfig, spec: EnvSpec) -> VectorEnv:
    kwargs = dict(config.env_kwargs)
    creator = spec.vector_entry_point
    if isinstance(creator, str):
        creator = gymnasium.envs.registration.load_env_creator(creator)
    if config.max_episode_steps is not None:
        if _accepts_kwarg(creator, "max_episode_steps"):
            kwargs["max_episode_steps"] = config.max_episode_steps
        else:
            warnings.warn(
                f"{config.env_id}'s vector entry point takes no max_episode_steps; "
                f"ignoring max_episode_steps={config.max_episode_steps}",
                stacklevel=3,
            )
    return gymnasium.make_vec(
        config.env_id, num_envs=config.num_envs, vectorization_mode="vector_entry_point", **kwargs
    )


def _make_sync_env(config: DQNConfig) -> VectorEnv:
    kwargs = dict(config.env_kwargs)
    if config.max_episode_steps is not None:
        kwargs["max_episode_steps"] = config.max_episode_steps  # gymnasium.make's TimeLimit
    return gymnasium.make_vec(
        config.env_id,
        num_envs=config.num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        **kwargs,
    )


def make_vector_env(config: DQNConfig) -> VectorEnv:
    """The training vector env, per ``config.vectorization``.

    "auto" uses the id's vector entry point when it registers one whose
    autoreset mode is SAME_STEP (e.g. the natively batched daac envs), else a
    ``SyncVectorEnv`` with SAME_STEP autoreset (e.g. CartPole-v1, whose native
    vector env is NEXT_STEP).

    Raises:
        DaacInputError: unknown id, a non-Discrete action space or an autoreset
            mode other than SAME_STEP.
    """
    _import_env_package(config.env_id)
    try:
        spec = gymnasium.spec(config.env_id)
    except gymnasium.error.Error as exc:
        raise DaacInputError(f"unknown environment: {exc}", field="env_id") from None
    mode = config.vectorization
    if mode == "vector_entry_point" and spec.vector_entry_point is None:
        raise DaacInputError(
            f"{config.env_id} registers no vector entry point",
            field="vectorization",
            expected="'auto' or 'sync'",
        )
    envs: VectorEnv | None = None
    if mode != "sync" and spec.vector_entry_point is not None:
        envs = _make_entry_point_env(config, spec)
        if mode == "auto" and envs.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            envs.close()
            envs = None
    if envs is None:
        envs = _make_sync_env(config)
    autoreset = envs.metadata.get("autoreset_mode")
    if autoreset != AutoresetMode.SAME_STEP:
        envs.close()
        raise DaacInputError(
            f"{config.env_id} vector env uses autoreset mode {autoreset!r}",
            field="env_id",
            expected="AutoresetMode.SAME_STEP",
        )
    if not isinstance(envs.single_action_space, gymnasium.spaces.Discrete):
        envs.close()
        raise DaacInputError(
            f"{config.env_id} has action space {envs.single_action_space}",
            field="env_id",
            expected="a Discrete action space",
        )
    return envs


def _obs_shape(space: gymnasium.Space) -> tuple[int, ...] | dict[str, tuple[int, ...]]:
    if isinstance(space, gymnasium.spaces.Dict):
        return {k: tuple(s.shape) for k, s in space.spaces.items()}
    if space.shape is None:
        raise DaacInputError(f"unsupported observation space {space}", field="env_id")
    return tuple(space.shape)


def network_spec_for(
    network: Mapping[str, Any], obs_space: gymnasium.Space, num_actions: int
) -> dict[str, Any]:
    """Complete a config's partial network spec with what the env fixes.

    Raises:
        DaacInputError: the spec contradicts the env (input size, action count).
    """
    spec = dict(network)
    kind = spec.get("kind")
    fixed: dict[str, Any] = {"num_actions": int(num_actions)}
    shape = _obs_shape(obs_space)
    if kind == "mlp":
        assert isinstance(shape, tuple)
        fixed["obs_dim"] = int(np.prod(shape))
    elif kind == "avoid":
        assert isinstance(shape, tuple)
        fixed["beams"] = int(shape[0])
    elif kind == "goal":
        if shape != (2,):
            raise DaacInputError(
                f"a goal network needs a (2,) observation, the env gives {shape}",
                field="network.kind",
            )
    elif kind == "nav":
        if not isinstance(shape, dict) or set(shape) != {"scan", "goal"}:
            raise DaacInputError(
                f"a nav network needs a Dict(scan, goal) observation, the env gives {shape}",
                field="network.kind",
            )
        fixed["beams"] = int(shape["scan"][0])
    for key, value in fixed.items():
        if key in spec and spec[key] != value:
            raise DaacInputError(
                f"network.{key} = {spec[key]!r} but the environment needs {value!r}",
                field=f"network.{key}",
            )
        spec[key] = value
    return spec


def real_next_obs(next_obs: Any, infos: Mapping[str, Any], done: np.ndarray) -> Any:
    """The true successor of each transition under SAME_STEP autoreset.

    For sub-envs whose episode ended (``done``), ``next_obs`` already holds the
    reset observation; the last observation of the episode is taken from
    ``infos["final_obs"]`` (an object array of per-env observations, or a
    batched array / dict of arrays) where ``infos["_final_obs"]`` is set.

    Raises:
        RuntimeError: an episode ended without a final observation.
    """
    idx = np.flatnonzero(done)
    if idx.size == 0:
        return next_obs
    final = infos.get("final_obs")
    mask = np.asarray(infos.get("_final_obs", np.zeros_like(done)), dtype=bool)
    if final is None or not mask[idx].all():
        raise RuntimeError(
            "an episode ended without infos['final_obs']: the vector env must use "
            "AutoresetMode.SAME_STEP and report final observations"
        )
    if isinstance(next_obs, Mapping):
        out: Any = {k: np.array(v, dtype=np.float32, copy=True) for k, v in next_obs.items()}
        for i in idx:
            row = final[i] if _is_object_array(final) else {k: final[k][i] for k in out}
            for k in out:
                out[k][i] = row[k]
        return out
    out = np.array(next_obs, dtype=np.float32, copy=True)
    for i in idx:
        out[i] = final[i]
    return out


def td_targets(
    batch: Batch, target: torch.nn.Module, online: torch.nn.Module | None = None
) -> torch.Tensor:
    """TD targets of eq. (7) with n-step returns: ``R + discount * (1 - d) * Q_target(s', a*)``.

    ``batch.rewards`` holds ``R = sum_{k<m} gamma^k r_{t+k}`` and
    ``batch.discount`` ``gamma^m`` (m = 1 for eq. 7 as written). ``a*`` is
    ``argmax_a Q_target(s', a)``, or ``argmax_a Q_online(s', a)`` when
    ``online`` is given (Double DQN).
    """
    next_obs = _to_torch(batch.next_obs)
    rewards = torch.from_numpy(batch.rewards)
    not_done = 1.0 - torch.from_numpy(batch.terminated)
    discount = torch.from_numpy(batch.discount)
    with torch.no_grad():
        if online is not None:
            best = online(next_obs).argmax(dim=1, keepdim=True)
            next_q = target(next_obs).gather(1, best).squeeze(1)
        else:
            next_q = target(next_obs).max(dim=1).values
        return rewards + discount * not_done * next_q


def _is_object_array(x: Any) -> bool:
    return isinstance(x, np.ndarray) and x.dtype == object


def _to_torch(obs: Any) -> Any:
    if isinstance(obs, Mapping):
        return {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) for k, v in obs.items()}
    return torch.as_tensor(np.asarray(obs), dtype=torch.float32)


def _obs_arrays(obs: Any, prefix: str) -> dict[str, np.ndarray]:
    if isinstance(obs, Mapping):
        return {f"{prefix}.{k}": np.asarray(v, dtype=np.float32) for k, v in obs.items()}
    return {prefix: np.asarray(obs, dtype=np.float32)}


def _obs_equal(a: Any, b: Any) -> bool:
    if isinstance(a, Mapping):
        return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32))


def _find_attr(envs: VectorEnv, names: tuple[str, ...]) -> Any:
    """First attribute in ``names`` found on the vector env, its first sub-env or their
    simulator (``.core.sim`` of the daac envs)."""
    holders: list[Any] = [envs, getattr(envs, "unwrapped", envs)]
    sub = getattr(envs, "envs", None)
    if sub:
        holders += [sub[0], sub[0].unwrapped]
    for h in list(holders):
        core = getattr(h, "core", None)
        holders += [core, getattr(core, "sim", None)] if core is not None else []
    for h in holders:
        for n in names:
            value = getattr(h, n, None)
            if value is not None:
                return value
    return None


def input_spec(envs: VectorEnv, model: DuelingNet, env_id: str) -> dict[str, Any]:
    """What the network expects as input (sensor layout, units, scaling) for model.json."""
    spec: dict[str, Any] = {
        "env_id": env_id,
        "observation_space": str(envs.single_observation_space),
        "scaling": "(obs - obs_offset) / obs_scale, applied inside the network",
        "obs_offset": [float(v) for v in model.obs_offset.tolist()],
        "obs_scale": [float(v) for v in model.obs_scale.tolist()],
    }
    task = _find_attr(envs, ("task",))
    if dataclasses.is_dataclass(task) and not isinstance(task, type):
        spec["task"] = dataclasses.asdict(task)
    if model.kind in ("goal", "nav"):
        spec["goal"] = {"fields": ["d_g", "phi_g"], "units": ["m", "rad"]}
    if model.kind in ("avoid", "nav"):
        lidar = _find_attr(envs, ("lidar_config", "lidar"))
        if lidar is None:
            cfg = _find_attr(envs, ("config",))
            lidar = getattr(cfg, "lidar", None)
        fields = ("beams", "fov", "range_min", "range_max", "noise_std")
        if lidar is not None and all(hasattr(lidar, f) for f in fields):
            scan = {f: getattr(lidar, f) for f in fields}
            scan["source"] = "environment lidar config"
        else:
            scan = {
                "beams": C.LIDAR_BEAMS,
                "fov": C.LIDAR_FOV,
                "range_min": C.LIDAR_RANGE_MIN,
                "range_max": C.LIDAR_RANGE_MAX,
                "noise_std": C.LIDAR_NOISE_STD,
                "source": "daac.sim.constants (the env exposes no lidar config)",
            }
        scan["units"] = "m; fov in rad"
        scan["range_clip"] = float(scan["range_max"])  # ranges seen in training lie below this
        spec["scan"] = scan
    return spec


def action_table(envs: VectorEnv, num_actions: int) -> list[Any]:
    """The (v m/s, w rad/s) table of the discrete actions (Table 1 for the daac envs)."""
    table = _find_attr(envs, ("action_table", "actions"))
    if table is None:
        robot = _find_attr(envs, ("robot_config",))
        table = getattr(robot, "action_array", None)
    if table is not None:
        arr = np.asarray(table, dtype=np.float64)
        if arr.shape == (num_actions, 2):
            return arr.tolist()
    if num_actions == C.NUM_ACTIONS:
        return C.ACTIONS.tolist()
    return list(range(num_actions))


# -- run metadata ------------------------------------------------------------------------------


def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the source tree, or None where unavailable."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and sha else None


def versions() -> dict[str, str]:
    """Python and library versions recorded in config.json."""
    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
    }


# -- CSV logs --------------------------------------------------------------------------------


class _CsvLog:
    """An append-only CSV file that can be cut back to N data rows on resume."""

    def __init__(self, path: Path, fields: tuple[str, ...]) -> None:
        self.path = path
        self.fields = fields
        new = not path.exists() or path.stat().st_size == 0
        self.fh = path.open("a", newline="", encoding="utf-8")
        self.writer = csv.writer(self.fh)
        if new:
            self.writer.writerow(fields)
            self.fh.flush()

    @staticmethod
    def truncate(path: Path, rows: int, fields: tuple[str, ...]) -> int:
        """Keep the header and the first ``rows`` complete data rows; returns rows kept."""
        if not path.exists():
            atomic_write_bytes(path, (",".join(fields) + "\r\n").encode())
            return 0
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines(keepends=True)
        complete = [ln for ln in lines if ln.endswith("\n")]
        kept = complete[: rows + 1]
        atomic_write_bytes(path, "".join(kept).encode("utf-8"))
        return max(len(kept) - 1, 0)

    def row(self, values: tuple[Any, ...]) -> None:
        self.writer.writerow(values)

    def sync(self) -> None:
        """Flush and fsync: rows before a state checkpoint must be on disk."""
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _final_outcome(infos: Mapping[str, Any], i: int) -> str:
    """``final_info["outcome"]`` of sub-env ``i`` (daac envs), or "" when not reported."""
    final = infos.get("final_info")
    if not isinstance(final, Mapping) or "outcome" not in final:
        return ""
    mask = final.get("_outcome", infos.get("_final_info"))
    if mask is not None and not bool(np.asarray(mask)[i]):
        return ""
    return str(np.asarray(final["outcome"])[i])


class _ActionLog:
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


def _fmt(x: float) -> str:
    return f"{x:.10g}"


# -- the trainer -------------------------------------------------------------------------------


class _Trainer:
    """State and steps of one training run; ``train()`` is the public entry point."""

    def __init__(self, config: DQNConfig, run_dir: Path, resume: bool, progress: bool) -> None:
        self.config = config
        self.run_dir = run_dir
        self.progress_enabled = progress
        self.state_dir = run_dir / STATE_DIR
        self._check_run_dir(resume)
        torch.set_num_threads(config.torch_threads)

        self.envs = make_vector_env(config)
        try:
            self._setup(config, resume)
        except BaseException:
            self.close()
            raise

    def _setup(self, config: DQNConfig, resume: bool) -> None:
        """Everything after the envs exist (split out so a failure closes the envs)."""
        run_dir = self.run_dir
        self.num_envs = config.num_envs
        self.num_actions = int(self.envs.single_action_space.n)
        obs_space = self.envs.single_observation_space

        # One RNG path: everything random below comes from this Generator.
        self.rng = np.random.default_rng(config.seed)
        torch.manual_seed(int(self.rng.integers(0, 2**63 - 1)))
        self.reset_seed = int(self.rng.integers(0, 2**31 - 1))

        self.spec = network_spec_for(config.network, obs_space, self.num_actions)
        self.model = build_network(self.spec)
        self.target = build_network(self.spec)
        self.target.load_state_dict(self.model.state_dict())
        self.target.requires_grad_(False)
        impl = config.optimizer_impl
        opt_kw: dict[str, Any] = (
            {"fused": True} if impl == "fused" else {"foreach": impl == "foreach"}
        )
        self.optimizer = torch.optim.Adam(
            self.model.parameters(), lr=config.learning_rate, **opt_kw
        )
        self.buffer = ReplayBuffer(config.buffer_size, _obs_shape(obs_space), gamma=config.gamma)
        self.nstep = NStepAccumulator(
            config.n_step, config.gamma, self.num_envs, _obs_shape(obs_space)
        )

        # Counters (all saved in the training state).
        self.env_steps = 0
        self.vector_steps = 0
        self.episodes = 0
        self.updates = 0
        self.update_credit = 0  # env steps collected since the last update round
        self.update_rows = 0
        self.loss_sum = 0.0
        self.q_sum = 0.0
        self.since_log = 0
        self.wall_before = 0.0  # wall time of earlier sessions
        self.ep_return = np.zeros(self.num_envs, dtype=np.float64)
        self.ep_length = np.zeros(self.num_envs, dtype=np.int64)
        self.recent: deque[float] = deque(maxlen=100)
        self.recent_outcomes: deque[str] = deque(maxlen=100)
        self.action_log = _ActionLog(self.num_envs, self.num_actions)
        self.next_checkpoint = config.checkpoint_every_updates or 0

        self.obs: Any = None
        self.seeker: WaypointSeeker | None = None
        self.pose = np.zeros((self.num_envs, 3))
        if config.seek_prob > 0:
            from daac.agents.pretrained import load_weights

            goal_net, _ = load_weights(config.seek_weights)
            self.seeker = WaypointSeeker(goal_net, config.seek_extent, config.seek_reach)
        self.session_start = time.perf_counter()
        self.update_time = 0.0
        self.env_time = 0.0
        self._rate_mark = (time.perf_counter(), 0, 0)  # (time, updates, env steps)

        if resume:
            self._resume()
        else:
            self.obs, infos = self.envs.reset(seed=self.reset_seed)
            self._start_seeker(infos)
            self._write_config_json(resumes=[])
        self._rate_mark = (time.perf_counter(), self.updates, self.env_steps)
        self.episode_log = _CsvLog(run_dir / "episodes.csv", EPISODE_FIELDS)
        self.update_log = _CsvLog(run_dir / "updates.csv", UPDATE_FIELDS)
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=self.env_steps if resume else None)

    # -- setup ------------------------------------------------------------------------
    def _start_seeker(self, infos: Mapping[str, Any]) -> None:
        """New waypoints for fresh episodes (waypoint-seeking exploration only)."""
        if self.seeker is not None:
            self.pose = self._infos_pose(infos)
            self.seeker.reset(self.num_envs, self.rng)

    def _infos_pose(self, infos: Mapping[str, Any]) -> np.ndarray:
        if "pose" not in infos:
            raise DaacInputError(
                f"{self.config.env_id} reports no info['pose']",
                field="seek_prob",
                expected="0 for environments without poses (seeking needs them)",
            )
        return np.asarray(infos["pose"], dtype=np.float64).reshape(self.num_envs, 3)

    def _check_run_dir(self, resume: bool) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        has_state = (self.state_dir / "state.json").exists()
        if resume and not has_state:
            raise DaacInputError(
                "nothing to resume: no training state",
                file=self.state_dir / "state.json",
                hint="start the run without resume",
            )
        if not resume and (has_state or (self.run_dir / "episodes.csv").exists()):
            raise DaacInputError(
                "run directory already holds a run",
                file=self.run_dir,
                hint="pass resume=True to continue it, or choose a new directory",
            )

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

    def _resume(self) -> None:
        """Restore model, target, optimizer, replay, RNGs, counters, envs and logs."""
        cfg_path = self.run_dir / "config.json"
        saved = read_json(cfg_path, what="run config")
        old = config_from_dict(saved.get("config", {}), file=cfg_path)
        changed = sorted(
            k
            for k, v in self.config.to_dict().items()
            if old.to_dict()[k] != v and k not in RESUMABLE_CHANGES
        )
        if changed:
            raise DaacInputError(
                f"config differs from the run being resumed in {', '.join(changed)}",
                file=cfg_path,
                hint="only " + ", ".join(sorted(RESUMABLE_CHANGES)) + " may change on resume",
            )
        tensors, arrays, meta = load_training_state(self.state_dir)
        c = meta["counters"]
        try:
            self.model.load_state_dict({k[6:]: v for k, v in tensors.items() if k[:6] == "model."})
            self.target.load_state_dict(
                {k[7:]: v for k, v in tensors.items() if k[:7] == "target."}
            )
            self.optimizer.load_state_dict(unflatten_optimizer_state(tensors, meta["optimizer"]))
            self.buffer.load_state_dict(
                {
                    "arrays": {k[7:]: v for k, v in arrays.items() if k[:7] == "replay."},
                    "scalars": meta["replay"],
                }
            )
            nstep = {k[6:]: v for k, v in arrays.items() if k[:6] == "nstep."}
            if nstep:
                self.nstep.load_state_dict({"arrays": nstep, "scalars": meta["nstep"]})
            elif self.config.n_step > 1:  # states saved before n_step existed are 1-step
                raise ValueError("it holds no n-step accumulator")
        except (RuntimeError, KeyError, ValueError) as exc:
            raise DaacInputError(
                f"training state does not fit this run: {exc}", file=self.state_dir / "state.json"
            ) from None
        torch.set_rng_state(tensors["rng.torch"])
        self.rng.bit_generator.state = meta["numpy_rng"]
        self.reset_seed = int(meta["reset_seed"])
        for key in (
            "env_steps", "vector_steps", "episodes", "updates", "update_credit", "update_rows",
            "since_log", "next_checkpoint",
        ):  # fmt: skip
            setattr(self, key, int(c[key]))
        self.loss_sum, self.q_sum = float(c["loss_sum"]), float(c["q_sum"])
        self.wall_before = float(c["wall_time"])
        self.ep_return = arrays["ep_return"].astype(np.float64).copy()
        self.ep_length = arrays["ep_length"].astype(np.int64).copy()
        self.recent = deque((float(x) for x in arrays["recent"]), maxlen=100)
        self.recent_outcomes = deque(map(str, c.get("recent_outcomes", [])), maxlen=100)
        if self.seeker is not None:
            self.seeker.waypoints = arrays["seek.waypoints"].astype(np.float64).copy()
            self.pose = arrays["seek.pose"].astype(np.float64).copy()
        log = arrays["action_log"].astype(np.int64)
        self.action_log.extend(log)
        saved_obs = (
            {k[4:]: v for k, v in arrays.items() if k.startswith("obs.")}
            if self.buffer.is_dict
            else arrays["obs"]
        )
        self.obs = self._replay_envs(log, saved_obs)
        n_ep = _CsvLog.truncate(self.run_dir / "episodes.csv", self.episodes, EPISODE_FIELDS)
        n_up = _CsvLog.truncate(self.run_dir / "updates.csv", self.update_rows, UPDATE_FIELDS)
        if n_ep != self.episodes or n_up != self.update_rows:
            warnings.warn(
                f"{self.run_dir}: CSV logs hold fewer rows than the checkpoint counted "
                f"(episodes {n_ep}/{self.episodes}, updates {n_up}/{self.update_rows})",
                stacklevel=2,
            )
        resumes = list(saved.get("resumes", []))
        resumes.append({"at_updates": self.updates, "at_env_steps": self.env_steps})
        self._write_config_json(resumes)

    def _replay_envs(self, log: np.ndarray, saved_obs: Any) -> Any:
        """Bring the envs back to the checkpointed state by re-running the logged actions.

        Environments are deterministic given the reset seed and the actions, so
        this restores their exact state (pose, goal, RNG) without any env
        support for saving state. If the result differs from the saved
        observation (e.g. the env code changed), the envs start fresh episodes.
        """
        obs, _ = self.envs.reset(seed=self.reset_seed)
        for actions in log:
            obs, *_ = self.envs.step(actions)
        if _obs_equal(obs, saved_obs):
            return obs
        warnings.warn(
            f"{self.run_dir}: replaying {len(log)} logged env steps did not reproduce the "
            "checkpointed observation (did the environment change?); starting fresh episodes",
            stacklevel=2,
        )
        self._store(self.nstep.flush(saved_obs))  # the abandoned episodes end by truncation
        self.ep_return[:] = 0.0
        self.ep_length[:] = 0
        self.reset_seed = int(self.rng.integers(0, 2**31 - 1))
        self.action_log = _ActionLog(self.num_envs, self.num_actions)
        obs, infos = self.envs.reset(seed=self.reset_seed)
        self._start_seeker(infos)
        return obs

    # -- checkpoints ------------------------------------------------------------------
    def wall_time(self) -> float:
        return self.wall_before + (time.perf_counter() - self.session_start)

    def save_state(self) -> None:
        """Atomic training-state checkpoint in run_dir/state (after syncing the CSV logs)."""
        self.episode_log.sync()
        self.update_log.sync()
        opt_tensors, opt_doc = flatten_optimizer_state(self.optimizer.state_dict())
        tensors = {f"model.{k}": v for k, v in model_tensors(self.model).items()}
        tensors.update({f"target.{k}": v for k, v in model_tensors(self.target).items()})
        tensors.update(opt_tensors)
        tensors["rng.torch"] = torch.get_rng_state()
        replay = self.buffer.state_dict()
        arrays = {f"replay.{k}": v for k, v in replay["arrays"].items()}
        nstep = self.nstep.state_dict()
        arrays.update({f"nstep.{k}": v for k, v in nstep["arrays"].items()})
        arrays.update(_obs_arrays(self.obs, "obs"))
        arrays["action_log"] = self.action_log.array()
        arrays["ep_return"] = self.ep_return.copy()
        arrays["ep_length"] = self.ep_length.copy()
        arrays["recent"] = np.asarray(list(self.recent), dtype=np.float64)
        if self.seeker is not None:
            arrays["seek.waypoints"] = self.seeker.waypoints.copy()
            arrays["seek.pose"] = self.pose.copy()
        counters = {
            "env_steps": self.env_steps,
            "vector_steps": self.vector_steps,
            "episodes": self.episodes,
            "updates": self.updates,
            "update_credit": self.update_credit,
            "update_rows": self.update_rows,
            "since_log": self.since_log,
            "next_checkpoint": self.next_checkpoint,
            "loss_sum": self.loss_sum,
            "q_sum": self.q_sum,
            "wall_time": self.wall_time(),
            "recent_outcomes": list(self.recent_outcomes),
        }
        meta = {
            "counters": counters,
            "optimizer": opt_doc,
            "replay": replay["scalars"],
            "nstep": nstep["scalars"],
            "numpy_rng": self.rng.bit_generator.state,
            "reset_seed": self.reset_seed,
            "config": self.config.to_dict(),
        }
        save_training_state(
            self.state_dir,
            tag=f"u{self.updates}-s{self.vector_steps}",
            tensors=tensors,
            arrays=arrays,
            meta=meta,
        )

    # -- learning ---------------------------------------------------------------------
    def select_actions(self, epsilon: float) -> np.ndarray:
        """Epsilon-greedy over the N sub-envs, with waypoint seeking if ``seek_prob`` > 0.

        RNG draws do not depend on the network.
        """
        explore = self.rng.random(self.num_envs) < epsilon
        random_actions = self.rng.integers(0, self.num_actions, size=self.num_envs)
        if self.seeker is not None:
            seek = self.rng.random(self.num_envs) < self.config.seek_prob
            random_actions = np.where(
                explore | ~seek, random_actions, self.seeker.actions(self.pose)
            )
            explore = explore | seek
        if explore.all():
            return random_actions
        with torch.inference_mode():
            greedy = self.model(_to_torch(self.obs)).argmax(dim=1).numpy()
        return np.where(explore, random_actions, greedy)

    def _store(self, transitions: Batch) -> None:
        """Append what the n-step accumulator released to the replay."""
        if len(transitions.actions):
            t = transitions
            self.buffer.add_batch(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.discount)

    def td_update(self, batch: Batch) -> tuple[float, float]:
        """One gradient step on eq. (6) with n-step targets from eq. (7); returns (loss, mean Q)."""
        cfg = self.config
        target = td_targets(batch, self.target, self.model if cfg.double_dqn else None)
        obs = _to_torch(batch.obs)
        actions = torch.from_numpy(batch.actions).unsqueeze(1)
        q = self.model(obs).gather(1, actions).squeeze(1)
        loss_fn = F.smooth_l1_loss if cfg.loss == "huber" else F.mse_loss
        loss = loss_fn(q, target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        if self.updates % cfg.target_update_period == 0:
            self.sync_target()
        return float(loss.item()), float(q.detach().mean().item())

    def sync_target(self) -> None:
        """theta_target <- tau * theta + (1 - tau) * theta_target (a copy when tau = 1)."""
        if self.config.tau >= 1.0:
            self.target.load_state_dict(self.model.state_dict())
            return
        with torch.no_grad():
            for t, s in zip(self.target.parameters(), self.model.parameters(), strict=True):
                t.lerp_(s, self.config.tau)

    def log_updates(self) -> None:
        now, u0, s0 = time.perf_counter(), *self._rate_mark[1:]
        dt = max(now - self._rate_mark[0], 1e-9)
        ups, sps = (self.updates - u0) / dt, (self.env_steps - s0) / dt
        self._rate_mark = (now, self.updates, self.env_steps)
        loss, mean_q = self.loss_sum / self.since_log, self.q_sum / self.since_log
        self.update_log.row((self.updates, _fmt(loss), _fmt(mean_q), f"{ups:.1f}", f"{sps:.1f}"))
        self.update_rows += 1
        for tag, value in (
            ("train/loss", loss),
            ("train/mean_q", mean_q),
            ("perf/updates_per_s", ups),
            ("perf/env_steps_per_s", sps),
        ):
            self.tb.add_scalar(tag, value, self.env_steps)
        self.loss_sum = self.q_sum = 0.0
        self.since_log = 0
        self.last_rates = (ups, sps)

    # -- the loop ---------------------------------------------------------------------
    def run(
        self, callback: Callable[[TrainProgress], None] | None, max_updates: int | None
    ) -> TrainResult:
        cfg = self.config
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.last_rates = (0.0, 0.0)
        bar = Progress(
            TextColumn("[bold]episodes"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("ret10 {task.fields[ret10]}  eps {task.fields[eps]}  {task.fields[ups]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            disable=not self.progress_enabled,
        )
        stopped_by = "episodes"
        last_draw = 0.0
        with bar:
            task = bar.add_task(
                "train", total=cfg.total_episodes, completed=self.episodes, ret10="-", eps="-",
                ups="-",
            )  # fmt: skip
            while True:
                if self.episodes >= cfg.total_episodes:
                    stopped_by = "episodes"
                    break
                if cfg.max_env_steps is not None and self.env_steps >= cfg.max_env_steps:
                    stopped_by = "max_env_steps"
                    break
                if max_updates is not None and self.updates >= max_updates:
                    stopped_by = "max_updates"
                    break
                checkpointed = self.step()
                now = time.perf_counter()
                if self.progress_enabled and now - last_draw > 0.25:
                    last_draw = now
                    r10 = list(self.recent)[-10:]
                    outs = [o for o in self.recent_outcomes if o]
                    succ = f" succ100 {outs.count('success') / len(outs):.0%}" if outs else ""
                    bar.update(
                        task,
                        completed=self.episodes,
                        ret10=(f"{np.mean(r10):.2f}" if r10 else "-") + succ,
                        eps=f"{cfg.epsilon(self.episodes, self.env_steps):.3f}",
                        ups=f"{self.last_rates[0]:.0f} upd/s {self.last_rates[1]:.0f} steps/s",
                    )
                if callback is not None:
                    callback(
                        TrainProgress(
                            episodes=self.episodes,
                            env_steps=self.env_steps,
                            updates=self.updates,
                            epsilon=cfg.epsilon(self.episodes, self.env_steps),
                            checkpointed=checkpointed,
                        )
                    )
            bar.update(task, completed=self.episodes)
        return self.finish(stopped_by)

    def step(self) -> bool:
        """One vector step, its episode bookkeeping and the updates it pays for.

        Returns True when a training-state checkpoint was written.
        """
        cfg = self.config
        epsilon = cfg.epsilon(self.episodes, self.env_steps)
        actions = self.select_actions(epsilon)
        t0 = time.perf_counter()
        next_obs, rewards, terminated, truncated, infos = self.envs.step(actions)
        self.env_time += time.perf_counter() - t0
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        done = terminated | truncated
        true_next = real_next_obs(next_obs, infos, done)
        if self.seeker is not None:
            self.pose = self._infos_pose(infos)
            self.seeker.update(self.pose, done, self.rng)
        self._store(self.nstep.push(self.obs, actions, rewards, true_next, terminated, truncated))
        self.action_log.append(actions)
        self.obs = next_obs
        self.vector_steps += 1
        self.env_steps += self.num_envs
        self.ep_return += np.asarray(rewards, dtype=np.float64)
        self.ep_length += 1
        for i in np.flatnonzero(done):
            if self.episodes < cfg.total_episodes:
                self.episodes += 1
                ret, length = float(self.ep_return[i]), int(self.ep_length[i])
                outcome = _final_outcome(infos, i)
                self.recent.append(ret)
                self.recent_outcomes.append(outcome)
                self.episode_log.row(
                    (self.episodes, self.env_steps, _fmt(ret), length, _fmt(epsilon),
                     f"{self.wall_time():.3f}", outcome)
                )  # fmt: skip
                if outcome:
                    self.tb.add_scalar("episode/success", outcome == "success", self.env_steps)
                self.tb.add_scalar("episode/return", ret, self.env_steps)
                self.tb.add_scalar("episode/length", length, self.env_steps)
                self.tb.add_scalar("episode/epsilon", epsilon, self.env_steps)
            self.ep_return[i] = 0.0
            self.ep_length[i] = 0

        if self.env_steps >= cfg.learning_starts and len(self.buffer) >= cfg.batch_size:
            self.update_credit += self.num_envs
            t0 = time.perf_counter()
            while self.update_credit >= cfg.train_freq:
                self.update_credit -= cfg.train_freq
                for _ in range(cfg.gradient_steps):
                    loss, mean_q = self.td_update(self.buffer.sample(cfg.batch_size, self.rng))
                    self.loss_sum += loss
                    self.q_sum += mean_q
                    self.since_log += 1
                    if self.updates % cfg.log_every_updates == 0:
                        self.log_updates()
            self.update_time += time.perf_counter() - t0
        if cfg.checkpoint_every_updates and self.updates >= self.next_checkpoint:
            while self.next_checkpoint <= self.updates:
                self.next_checkpoint += cfg.checkpoint_every_updates
            self.save_state()
            return True
        return False

    def finish(self, stopped_by: str) -> TrainResult:
        """Final state checkpoint, final model checkpoint, result.json; closes everything."""
        if self.since_log:
            self.log_updates()
        self.save_state()
        wall = self.wall_time()
        mean100 = float(np.mean(self.recent)) if self.recent else float("nan")
        result = TrainResult(
            run_dir=self.run_dir,
            model_dir=self.run_dir / MODEL_DIR,
            episodes=self.episodes,
            env_steps=self.env_steps,
            updates=self.updates,
            wall_time=wall,
            updates_per_s=self.updates / wall if wall > 0 else 0.0,
            env_steps_per_s=self.env_steps / wall if wall > 0 else 0.0,
            update_time=self.update_time,
            env_time=self.env_time,
            mean_return_last100=mean100,
            stopped_by=stopped_by,
        )
        metrics = result.to_dict()
        del metrics["run_dir"], metrics["model_dir"]
        save_checkpoint(
            self.run_dir / MODEL_DIR,
            self.model,
            {
                "input": input_spec(self.envs, self.model, self.config.env_id),
                "actions": action_table(self.envs, self.num_actions),
                "config": self.config.to_dict(),
                "metrics": metrics,
                "versions": versions(),
                "git_commit": git_commit(),
            },
        )
        atomic_write_json(self.run_dir / "result.json", result.to_dict())
        return result

    def close(self) -> None:
        for name in ("episode_log", "update_log"):
            log = getattr(self, name, None)
            if log is not None:
                log.close()
        tb = getattr(self, "tb", None)
        if tb is not None:
            tb.close()
        self.envs.close()


def train(
    config: DQNConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    callback: Callable[[TrainProgress], None] | None = None,
    max_updates: int | None = None,
) -> TrainResult:
    """Train a dueling DQN per ``config``, logging and checkpointing into ``run_dir``.

    Args:
        config: the run's hyper-parameters (see :class:`DQNConfig`, ``PRESETS``).
        run_dir: output directory; must not hold another run unless ``resume``.
        resume: continue the run in ``run_dir`` from its last training-state
            checkpoint (only fields in ``RESUMABLE_CHANGES`` may differ).
        progress: show a rich progress bar.
        callback: called with a :class:`TrainProgress` after every vector step;
            an exception raised there stops the run without a final save (as a
            kill would).
        max_updates: stop cleanly (final state and model saved) at this many updates.

    Returns:
        The run's :class:`TrainResult`; the final model is in ``run_dir/model``.
    """
    threads = torch.get_num_threads()
    try:
        trainer = _Trainer(config, Path(run_dir), resume, progress)
    except BaseException:
        torch.set_num_threads(threads)
        raise
    try:
        return trainer.run(callback, max_updates)
    finally:
        trainer.close()
        torch.set_num_threads(threads)


def read_episodes_csv(run_dir: str | Path) -> dict[str, np.ndarray]:
    """episodes.csv as a dict of column arrays (float64; text columns such as outcome: str)."""
    path = Path(run_dir) / "episodes.csv"
    text = path.read_text(encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return {k: np.zeros(0) for k in EPISODE_FIELDS}
    header, body = rows[0], [r for r in rows[1:] if r]
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        column = [r[i] for r in body]
        try:
            out[name] = np.asarray([float(v) for v in column], dtype=np.float64)
        except ValueError:  # a text column (outcome)
            out[name] = np.asarray(column, dtype=str)
    return out


__all__ = [
    "EPISODE_FIELDS",
    "UPDATE_FIELDS",
    "TrainProgress",
    "TrainResult",
    "make_vector_env",
    "network_spec_for",
    "read_episodes_csv",
    "real_next_obs",
    "td_targets",
    "train",
]
