"""TaskCore: the state of N robots doing one task, stepped by the fused kernel.

Both the single Gymnasium envs (N = 1) and the native vector envs wrap one
TaskCore; neither adds physics of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daac.envs import _kernel as K
from daac.envs.config import TaskConfig
from daac.errors import DaacInputError
from daac.sim.batch import BatchSim
from daac.sim.kernels import PARALLEL_MIN
from daac.sim.scenario import Episode, Scenario

_TERM_KEYS = tuple(f"reward_{name}" for name in K.TERM_NAMES)


class TaskCore:
    """N robots of one scenario doing one task (``mode``: goal, avoid or nav).

    ``parallel`` spreads the robots over numba's threads. Off by default: the
    serial kernel already runs ~2e5 steps/s on one core and leaves the other
    core to the learner; threaded kernels stall when the cores are contended.
    """

    def __init__(
        self, scenario: Scenario, num: int, mode: int, task: TaskConfig, parallel: bool = False
    ) -> None:
        if mode != K.MODE_AVOID and scenario.max_goals < 1:
            raise DaacInputError(
                f"scenario '{scenario.name}' has no goals",
                field="scenario",
                expected="a scenario whose episodes have goals",
            )
        self.scenario = scenario
        self.mode = mode
        self.task = task
        self.num = num
        self.sim: BatchSim = scenario.make_sim(num)
        self.params = task.as_params()
        cap = task.max_episode_steps if mode != K.MODE_NAV else None
        self.max_steps = int(cap or scenario.max_steps_per_goal)
        kgoals = max(scenario.max_goals, 1)
        self.goals = np.zeros((num, kgoals, 2))
        self.ist = np.zeros((num, 4), dtype=np.int64)
        self.fst = np.zeros((num, 3))
        self.reward = np.zeros(num)
        self.terms = np.zeros((num, 5))
        self.outcome = np.zeros(num, dtype=np.int8)
        self.goal_obs = np.zeros((num, 2))
        self.parallel = parallel and num >= PARALLEL_MIN
        self.sim.parallel = self.parallel
        self._kernel = K.task_step_parallel if self.parallel else K.task_step_serial
        self.n_actions = len(self.sim.action_table)

    # -- episodes -----------------------------------------------------------------
    def reset(
        self, idx: np.ndarray, rng: np.random.Generator, episode_index: np.ndarray | None = None
    ) -> None:
        """Start new episodes in the slots ``idx`` and observe them."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        goals, ngoals = self.scenario.reset_slots(self.sim, idx, rng, episode_index)
        self._begin(idx, goals, ngoals, rng)

    def load_episodes(
        self, idx: np.ndarray, episodes: list[Episode], rng: np.random.Generator
    ) -> None:
        """Start the given episodes (world, start, goals) in the slots ``idx`` and observe them.

        Like :meth:`reset`, but the caller chooses each episode (the evaluation
        runner draws them itself so an episode does not depend on batching).
        """
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        if len(idx) != len(episodes):
            raise ValueError(f"{len(idx)} slots but {len(episodes)} episodes")
        goal_arrays = [np.asarray(ep.goals, dtype=np.float64).reshape(-1, 2) for ep in episodes]
        goals = np.zeros((len(idx), max((len(g) for g in goal_arrays), default=0), 2))
        for j, (i, ep, g) in enumerate(zip(idx, episodes, goal_arrays, strict=True)):
            self.sim.set_world(int(i), ep.world)
            self.sim.pose[i] = ep.start
            goals[j, : len(g)] = g
        self._begin(idx, goals, np.array([len(g) for g in goal_arrays], dtype=np.int64), rng)

    def _begin(
        self, idx: np.ndarray, goals: np.ndarray, ngoals: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Reset the task state of slots whose world and pose are in place; observe them."""
        k = goals.shape[1]
        if k > self.goals.shape[1]:
            grown = np.zeros((self.num, k, 2))
            grown[:, : self.goals.shape[1]] = self.goals
            self.goals = grown
        self.goals[idx] = 0.0
        self.goals[idx, :k] = goals
        self.ist[idx] = 0
        self.ist[idx, 1] = ngoals
        self.fst[idx] = 0.0
        self.outcome[idx] = K.RUNNING
        self.reward[idx] = 0.0
        self.terms[idx] = 0.0
        K.refresh_goal_obs(idx, self.sim.pose, self.goals, self.ist, self.fst, self.goal_obs)
        self.sim.observe(idx, rng)
        if (self.sim.clearance[idx] <= 0.0).any():
            bad = int(idx[np.flatnonzero(self.sim.clearance[idx] <= 0.0)[0]])
            raise DaacInputError(
                f"episode starts in collision at pose {self.sim.pose[bad]}",
                field=f"scenario '{self.scenario.name}' start",
            )

    def step(self, actions: np.ndarray, rng: np.random.Generator) -> None:
        """One decision step for every slot (the caller resets finished ones).

        ``actions`` is an int64 array of shape (num,) already checked by the caller.
        """
        sim = self.sim
        off = sim.noise_offsets(self.num, rng)
        self._kernel(
            self.mode,
            actions,
            sim.action_table,
            sim.robot.dt,
            sim.robot.radius,
            sim.pose,
            sim.segs,
            sim.nseg,
            sim.circs,
            sim.ncirc,
            sim.use_grid,
            sim._occ,
            sim._gmeta,
            sim.beams,
            sim.lidar.range_max,
            sim.lidar.range_min,
            sim.lidar.noise_std,
            sim.noise_table,
            off,
            sim.scan,
            sim.true_scan,
            sim.clearance,
            self.goals,
            self.ist,
            self.fst,
            self.params,
            self.max_steps,
            self.reward,
            self.terms,
            self.outcome,
            self.goal_obs,
        )

    def check_actions(self, actions: object) -> np.ndarray:
        """Actions as an int64 array of shape (num,), or a clear ValueError."""
        acts = np.asarray(actions)
        if acts.shape != (self.num,) or acts.dtype.kind not in "iu":
            raise ValueError(f"actions must be {self.num} integers, got {actions!r}")
        if acts.min() < 0 or acts.max() >= self.n_actions:
            raise ValueError(f"actions must be in [0, {self.n_actions}), got {actions!r}")
        return acts.astype(np.int64, copy=False)

    @property
    def path_length(self) -> np.ndarray:
        """Distance driven this episode, metres (N,)."""
        return self.fst[:, 1]

    @property
    def episode_return(self) -> np.ndarray:
        """Sum of rewards this episode (N,)."""
        return self.fst[:, 2]

    # -- views --------------------------------------------------------------------
    @property
    def terminated(self) -> np.ndarray:
        return (self.outcome == K.SUCCESS) | (self.outcome == K.COLLISION)

    @property
    def truncated(self) -> np.ndarray:
        return self.outcome == K.TIMEOUT

    def info(self, i: int) -> dict[str, Any]:
        """The info dict of slot ``i`` (single env)."""
        sim = self.sim
        min_range = float(sim.scan[i].min())
        info: dict[str, Any] = dict(zip(_TERM_KEYS, self.terms[i].tolist(), strict=True))
        info["pose"] = sim.pose[i].copy()
        info["outcome"] = K.OUTCOMES[self.outcome[i]]
        info["goals_reached"] = int(self.ist[i, 0])
        info["min_range"] = min_range
        info["clearance"] = float(sim.clearance[i])
        info["danger"] = min_range < self.task.c_danger
        info["steps"] = int(self.ist[i, 2])
        info["path_length"] = float(self.fst[i, 1])
        return info

    def batch_info(self) -> dict[str, Any]:
        """Per-slot info arrays (vector env); copies, safe to keep."""
        sim = self.sim
        min_range = sim.scan.min(axis=1)
        info: dict[str, Any] = {
            "pose": sim.pose.copy(),
            "outcome": np.asarray(K.OUTCOMES)[self.outcome],
            "goals_reached": self.ist[:, 0].copy(),
            "min_range": min_range,
            "clearance": sim.clearance.copy(),
            "danger": min_range < self.task.c_danger,
            "steps": self.ist[:, 2].copy(),
            "path_length": self.path_length.copy(),
        }
        for k, name in enumerate(K.TERM_NAMES):
            info[f"reward_{name}"] = self.terms[:, k].copy()
        return info
