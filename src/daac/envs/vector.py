"""Native vector envs: N robots in one TaskCore, one fused kernel call per step.

Autoreset mode is SAME_STEP: when an episode ends, ``step`` returns the first
observation of the next episode in its place, the true last observation in
``infos["final_obs"]`` (a batched array, rows valid where ``infos["_final_obs"]``)
and the last step's info in ``infos["final_info"]`` (masks alike). Rewards,
terminations and truncations are those of the step that ended the episode.

Seeds: one numpy Generator steps all N robots. ``reset(seed=s)`` seeds it as Gymnasium
does; ``reset(seed=[s0, ..., s(N-1)])`` (Gymnasium's vector signature) seeds it from all
N entries together.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from daac.envs.base import ResetNeeded, describe_inputs, episode_option, resolve_scenario
from daac.envs.config import TaskConfig
from daac.envs.core import TaskCore
from daac.errors import DaacInputError
from daac.runtime.inputs import whole_number
from daac.sim.scenario import Scenario
from daac.sim.world_pool import WorldPool, poolable


def check_vector_args(num_envs: object, world_pool: object, parallel: object) -> None:
    """One DaacInputError for a robot count, pool depth or ``parallel`` flag that
    ``int()`` / ``bool()`` would turn into another one (2.5 robots ran 2, "3" ran 3,
    True ran 1, parallel="no" ran threaded)."""
    if not whole_number(num_envs, lo=1):
        raise DaacInputError(f"got {num_envs!r}", field="num_envs", expected="a whole number >= 1")
    if not whole_number(world_pool, lo=0):
        raise DaacInputError(
            f"got {world_pool!r}", field="world_pool", expected="a whole number >= 0 (0: no pool)"
        )
    if not isinstance(parallel, bool | np.bool_):
        raise DaacInputError(f"got {parallel!r}", field="parallel", expected="True or False")


def vector_seed(seed: object, num_envs: int) -> int | np.random.SeedSequence | None:
    """What seeds the one Generator of a native vector env: an int as Gymnasium takes it
    (it refuses a negative or non-int one itself), or a list of ``num_envs`` seeds
    (Gymnasium's vector signature) as one SeedSequence of them all, so two lists that
    differ give different episodes (the list's first entry alone did: [1, 2] was [1, 9]).
    A list of another length, or of anything but whole numbers >= 0, is a DaacInputError."""
    if not isinstance(seed, list | tuple):
        return seed  # type: ignore[return-value]
    if len(seed) != num_envs or not all(whole_number(s, lo=0) for s in seed):
        raise DaacInputError(
            f"got {seed!r}",
            field="seed",
            expected=f"a whole number >= 0, or a list of {num_envs} of them (one per robot)",
        )
    return int(seed[0]) if num_envs == 1 else np.random.SeedSequence([int(s) for s in seed])


class DaacVectorEnv(VectorEnv):
    """N robots of one task. Subclasses set the mode, the single spaces and ``_obs``.

    Args:
        num_envs: robots stepped together.
        scenario: built-in name, YAML path or Scenario (default: the task's training one).
        noise_std: override of the lidar noise (metres; 0 turns it off).
        lidar_range: shorter lidar maximum range (metres), e.g. eq. (18)'s d_l.
        action_set: the robot's action table, a name (``daac.sim.action_sets``) or pairs.
        parallel: spread robots over numba's threads (see ``TaskCore``).
        world_pool: draw this many episodes ahead in a background thread
            (``daac.sim.world_pool``; generated scenarios such as ``cluttered``); 0 draws
            each reset's world in place from the env's Generator.
        **task_kwargs: ``TaskConfig`` fields (reward constants, ``max_episode_steps``).
    """

    # VectorEnv declares metadata an instance attribute; every env shares this one dict.
    metadata: dict[str, Any] = {  # noqa: RUF012
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": [],
    }
    mode: ClassVar[int]
    default_scenario: ClassVar[str]
    single_env: ClassVar[type[Any]]  # its space and obs helpers are called on this vector env

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path | Scenario | None = None,
        noise_std: float | None = None,
        render_mode: str | None = None,
        parallel: bool = False,
        lidar_range: float | None = None,
        action_set: str | Sequence[Sequence[float]] | None = None,
        world_pool: int = 0,
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError("the native vector env does not render; use the single env")
        check_vector_args(num_envs, world_pool, parallel)
        self.num_envs = int(num_envs)
        self.scenario = resolve_scenario(
            self.default_scenario if scenario is None else scenario,
            noise_std,
            lidar_range,
            action_set,
        )
        defaults = self.single_env._task_defaults(None)  # type: ignore[arg-type]
        own = ("scenario", "noise_std", "lidar_range", "action_set", "world_pool", "parallel")
        self.task = TaskConfig.from_kwargs(own, **{**defaults, **task_kwargs})
        self.core = TaskCore(self.scenario, self.num_envs, self.mode, self.task, parallel)
        self.single_action_space = gym.spaces.Discrete(len(self.core.sim.action_table))
        self.action_space = gym.spaces.MultiDiscrete(
            np.full(self.num_envs, self.single_action_space.n)
        )
        self.single_observation_space = self.single_env._make_space(self)  # type: ignore[arg-type]
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._all = np.arange(self.num_envs)
        self._np_random: np.random.Generator | None = None
        self._needs_reset = True
        self.world_pool = int(world_pool)
        self._pool: WorldPool | None = None
        if self.world_pool and not poolable(self.scenario):
            WorldPool(self.scenario, 0, self.world_pool)  # raises the one clear error

    def _start(self, idx: np.ndarray, episodes: np.ndarray | None = None) -> None:
        """New episodes in slots ``idx``: from the pool if there is one, else drawn here."""
        if self._pool is not None and episodes is None:
            self.core.load_episodes(idx, self._pool.take(len(idx)), self.np_random)
        else:
            self.core.reset(idx, self.np_random, episodes)

    def close(self, **kwargs: Any) -> None:
        """Stop the world pool's thread, if any."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        super().close(**kwargs)

    def _obs(self) -> Any:
        return self.single_env._batch_obs(self.core)

    @property
    def action_table(self) -> np.ndarray:
        """(A, 2) table of (v m/s, w rad/s) per discrete action (Table 1 by default)."""
        return np.asarray(self.scenario.robot.action_array, dtype=np.float64)

    def input_spec(self) -> dict[str, Any]:
        """What the observation holds (task constants, goal fields, lidar), for model.json."""
        return describe_inputs(self.mode, self.task, self.scenario)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every robot. ``options={"episodes": [k0, k1, ...]}`` picks listed episodes."""
        ep = episode_option(options, self.scenario, self.num_envs)  # an error changes nothing
        s = vector_seed(seed, self.num_envs)
        if s is not None or self._np_random is None:
            if isinstance(s, np.random.SeedSequence):  # a list of seeds: no one int seed
                self._np_random, self._np_random_seed = np.random.Generator(np.random.PCG64(s)), -1
            else:
                self._np_random, self._np_random_seed = gym.utils.seeding.np_random(s)
            self.core.sim.seed_noise(self._np_random)
            if self.world_pool:
                if self._pool is not None:
                    self._pool.close()
                pool_seed = int(self._np_random.integers(2**63 - 1))
                self._pool = WorldPool(self.scenario, pool_seed, self.world_pool)
        self._start(self._all, ep)
        self._needs_reset = False
        return self._obs(), self.core.batch_info()

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        core = self.core
        if self._needs_reset:
            raise ResetNeeded("step() called before reset()")
        core.step(core.check_actions(actions), self.np_random)
        rewards = core.reward.copy()
        terminated = core.terminated
        truncated = core.truncated
        infos = core.batch_info()
        done = terminated | truncated
        if done.any():
            idx = np.flatnonzero(done)
            final_info = {**infos, "episode_return": core.episode_return.copy()}
            infos["final_obs"] = self._obs()
            infos["_final_obs"] = done
            infos["final_info"] = final_info
            infos["_final_info"] = done
            self._start(idx)
            infos.update(core.batch_info())
        return self._obs(), rewards, terminated, truncated, infos
