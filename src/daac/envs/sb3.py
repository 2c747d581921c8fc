"""Stable-Baselines3 ``VecEnv`` over a native daac vector env (needs the ``bench`` extra).

SB3 wraps single envs in a ``DummyVecEnv`` and steps them one by one; this
adapter hands SB3 the batched simulator instead (one fused kernel call steps
all N robots). The native env autoresets in the same step, as SB3 expects; the
last observation of a finished episode is in ``infos[i]["terminal_observation"]``
and a truncation is flagged ``infos[i]["TimeLimit.truncated"]``. ``is_success``
(every goal reached; for the avoidance task, survived) is in each info, so SB3's
success-rate logging works::

    from daac.envs import GoalReachingVectorEnv
    from daac.envs.sb3 import SB3VecEnv
    from stable_baselines3 import DQN

    env = SB3VecEnv(GoalReachingVectorEnv(num_envs=8))
    DQN("MlpPolicy", env).learn(10_000)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from daac.envs.vector import DaacVectorEnv

__all__ = ["SB3VecEnv"]


def _row(obs: Any, i: int) -> Any:
    """Row ``i`` of a batched observation (an array or a dict of arrays)."""
    if isinstance(obs, dict):
        return {k: v[i] for k, v in obs.items()}
    return obs[i]


def _infos(infos: dict[str, Any], n: int, keys: Iterable[str]) -> list[dict[str, Any]]:
    """Gymnasium's dict of per-slot arrays as SB3's list of per-env dicts."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key in keys:
        values = infos.get(key)
        if values is None or key.startswith("_"):
            continue
        for i in range(n):
            v = values[i]
            out[i][key] = v.item() if isinstance(v, np.generic) else v
    return out


class SB3VecEnv(VecEnv):
    """An SB3 VecEnv stepping all robots of a :class:`DaacVectorEnv` in one call."""

    def __init__(self, venv: DaacVectorEnv) -> None:
        self.venv = venv
        self.render_mode = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        seed = self._seeds[0]
        obs, infos = self.venv.reset(seed=seed)
        self._reset_seeds()
        self.reset_infos = _infos(infos, self.num_envs, infos.keys())
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        keys = [k for k in infos if k not in ("final_obs", "final_info")]
        out = _infos(infos, self.num_envs, keys)
        if dones.any():
            final_info = infos["final_info"]
            last = _infos(final_info, self.num_envs, final_info.keys())
            for i in np.flatnonzero(dones):
                out[i] = last[i]
                out[i]["terminal_observation"] = _row(infos["final_obs"], int(i))
                out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [None] * len(list(self._get_indices(indices)))
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
