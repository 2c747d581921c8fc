"""The training vector env: construction, SAME_STEP successors, and what the env states.

Vector envs must use ``AutoresetMode.SAME_STEP``: when an episode ends, the
observation returned by ``step`` is already the reset observation and the
true last observation is in ``infos["final_obs"]`` (mask ``infos["_final_obs"]``).
:func:`real_next_obs` recovers the true successor of every transition.
"""

from __future__ import annotations

import importlib
import inspect
import warnings
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import gymnasium
import numpy as np
import torch
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

from daac.agents.config import DQNConfig
from daac.errors import DaacInputError
from daac.sim import constants as C

ObsShape = tuple[int, ...] | dict[str, tuple[int, ...]]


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
    creator: Any = spec.vector_entry_point  # a callable, or its "module:name"
    if isinstance(creator, str):
        creator = gymnasium.envs.registration.load_env_creator(creator)
    if config.max_episode_steps is not None:
        if _accepts_kwarg(creator, "max_episode_steps"):
            kwargs["max_episode_steps"] = config.max_episode_steps
        else:
            warnings.warn(
                f"{config.env_id}'s vector entry point takes no max_episode_steps; "
                f"ignoring max_episode_steps={config.max_episode_steps}",
                stacklevel=4,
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
        DaacInputError: unknown id, a non-Discrete action space, an autoreset
            mode other than SAME_STEP, or what the env refuses (e.g. a lidar option that is
            no number: ``daac.envs.base.resolve_scenario``).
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


def obs_shape(space: gymnasium.Space) -> ObsShape:
    """The per-env observation shape: a tuple, or a dict of tuples for a Dict space."""
    if isinstance(space, gymnasium.spaces.Dict):
        return {k: _shape(s) for k, s in space.spaces.items()}
    return _shape(space)


def _shape(space: gymnasium.Space) -> tuple[int, ...]:
    if space.shape is None:
        raise DaacInputError(f"unsupported observation space {space}", field="env_id")
    return tuple(space.shape)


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


def _is_object_array(x: Any) -> bool:
    return isinstance(x, np.ndarray) and x.dtype == object


def to_torch(obs: Any) -> Any:
    """A batched observation (array or dict of arrays) as float32 tensors."""
    if isinstance(obs, Mapping):
        return {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) for k, v in obs.items()}
    return torch.as_tensor(np.asarray(obs), dtype=torch.float32)


def final_outcome(infos: Mapping[str, Any], i: int) -> str:
    """``final_info["outcome"]`` of sub-env ``i`` (daac envs), or "" when not reported."""
    final = infos.get("final_info")
    if not isinstance(final, Mapping) or "outcome" not in final:
        return ""
    mask = final.get("_outcome", infos.get("_final_info"))
    if mask is not None and not bool(np.asarray(mask)[i]):
        return ""
    return str(np.asarray(final["outcome"])[i])


# -- what the env states about itself (for model.json) ----------------------------------------


@runtime_checkable
class StatesInputs(Protocol):
    """An env that states what its observation holds and what its actions do (the daac envs)."""

    @property
    def action_table(self) -> np.ndarray:
        """(A, 2) table of (v m/s, w rad/s) per discrete action."""
        ...

    def input_spec(self) -> dict[str, Any]:
        """JSON-able description of the observation (task constants, goal fields, lidar)."""
        ...


def _stating_env(envs: VectorEnv) -> StatesInputs | None:
    """The env that states inputs: the vector env itself (native) or its first sub-env (sync)."""
    for env in (envs, envs.unwrapped):
        if isinstance(env, StatesInputs):
            return env
    if isinstance(envs, SyncVectorEnv) and envs.envs:
        sub = envs.envs[0].unwrapped
        if isinstance(sub, StatesInputs):
            return sub
    return None


def input_spec(
    envs: VectorEnv, obs_offset: list[float], obs_scale: list[float], env_id: str
) -> dict[str, Any]:
    """What the network expects as input (sensor layout, units, scaling) for model.json.

    The env states its own part (``StatesInputs.input_spec``); envs that state
    nothing (CartPole, test envs) get only the space and the scaling.
    """
    spec: dict[str, Any] = {
        "env_id": env_id,
        "observation_space": str(envs.single_observation_space),
        "scaling": "(obs - obs_offset) / obs_scale, applied inside the network",
        "obs_offset": obs_offset,
        "obs_scale": obs_scale,
    }
    env = _stating_env(envs)
    if env is not None:
        spec.update(env.input_spec())
    return spec


def action_table(envs: VectorEnv, num_actions: int) -> list[Any]:
    """The (v m/s, w rad/s) table of the discrete actions (Table 1 for the daac envs)."""
    env = _stating_env(envs)
    if env is not None:
        arr = np.asarray(env.action_table, dtype=np.float64)
        if arr.shape == (num_actions, 2):
            return arr.tolist()
    if num_actions == C.NUM_ACTIONS:
        return C.ACTIONS.tolist()
    return list(range(num_actions))
