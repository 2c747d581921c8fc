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
from daac.sim.kernels.state import PARALLEL_MIN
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
        if mode == K.MODE_NAV and task.max_episode_steps is not None:
            raise DaacInputError(  # it was ignored: the episode ran on to the per-goal cap
                f"got {task.max_episode_steps!r} for the navigation task",
                field="max_episode_steps",
                expected="None: the navigation task caps each goal at the scenario's "
                "max_steps_per_goal (a scenario file sets it; gymnasium.make(id, "
                "max_episode_steps=N) adds a TimeLimit)",
            )
        if task.crash_range > scenario.lidar.range_max:  # no beam reads farther: all crash
            raise DaacInputError(
                f"{task.crash_range:g} m is beyond the lidar's range_max "
                f"({scenario.lidar.range_max:g} m): every step would end as a crash",
                field="crash_range",
                expected=f"0 (off) or a distance <= {scenario.lidar.range_max:g} m",
            )
        self.scenario = scenario
        self.mode = mode
        self.task = task
        self.num = num
        self.sim: BatchSim = scenario.make_sim(num)
        cap = task.max_episode_steps if mode != K.MODE_NAV else None
        self.max_steps = int(cap or scenario.max_steps_per_goal)
        self.params = K.TaskParams.from_config(mode, task, self.max_steps)
        self.state = K.TaskState.zeros(num, max(scenario.max_goals, 1))
        self.out = K.TaskOutputs.zeros(num)
        self._pack_task_args()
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
            self.state = self.state._replace(goals=grown)
            self._pack_task_args()
        st = self.state
        st.goals[idx] = 0.0
        st.goals[idx, :k] = goals
        for counter in (st.goal_index, st.steps, st.goal_steps, st.d_prev):
            counter[idx] = 0
        st.path_length[idx] = 0.0
        st.episode_return[idx] = 0.0
        st.goal_count[idx] = ngoals
        self.outcome[idx] = K.RUNNING
        self.reward[idx] = 0.0
        self.terms[idx] = 0.0
        K.refresh_goal_obs(idx, self.sim.pose, *self._task_args[1:])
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
        params, state, out = self._task_args
        off = sim.noise_offsets(self.num, rng)
        self._kernel(actions, off, params, *sim.kernel_args, state, out)

    def _pack_task_args(self) -> None:
        # the plain tuples the entry kernel takes, packed once (see BatchSim.kernel_args)
        self._task_args = (tuple(self.params), tuple(self.state), tuple(self.out))

    def park(self, idx: np.ndarray) -> None:
        """Leave the slots ``idx`` without a new episode (e.g. at the end of an evaluation).

        The kernel steps every slot; a parked slot has no goals, so it never
        reads past its goal list. Its results stay readable until the next reset.
        """
        self.state.goal_count[idx] = 0

    def check_actions(self, actions: object) -> np.ndarray:
        """Actions as an int64 array of shape (num,), or a clear DaacInputError."""
        acts = np.asarray(actions)
        if acts.shape != (self.num,) or acts.dtype.kind not in "iu":
            raise DaacInputError(
                f"actions must be {self.num} integers, got {actions!r}",
                field="actions",
                expected=f"an integer array of shape ({self.num},)",
            )
        if acts.min() < 0 or acts.max() >= self.n_actions:
            raise DaacInputError(
                f"actions must be in [0, {self.n_actions}), got {actions!r}", field="actions"
            )
        return acts.astype(np.int64, copy=False)

    # -- named task state (the kernel's arrays themselves: read, do not write) -----
    @property
    def goals(self) -> np.ndarray:
        """(N, K, 2) each slot's goals, zero-padded past ``goal_count``."""
        return self.state.goals

    @property
    def goal_index(self) -> np.ndarray:
        """(N,) goals reached so far, i.e. the index of the current goal."""
        return self.state.goal_index

    @property
    def goal_count(self) -> np.ndarray:
        """(N,) goals in each slot's episode."""
        return self.state.goal_count

    @property
    def steps(self) -> np.ndarray:
        """(N,) decision steps taken this episode."""
        return self.state.steps

    @property
    def path_length(self) -> np.ndarray:
        """Distance driven this episode, metres (N,)."""
        return self.state.path_length

    @property
    def episode_return(self) -> np.ndarray:
        """Sum of rewards this episode (N,)."""
        return self.state.episode_return

    @property
    def reward(self) -> np.ndarray:
        """(N,) reward of the last step."""
        return self.out.reward

    @property
    def terms(self) -> np.ndarray:
        """(N, 5) the last reward's parts, columns ``TERM_NAMES``."""
        return self.out.terms

    @property
    def outcome(self) -> np.ndarray:
        """(N,) int8 outcome of the last step: RUNNING, SUCCESS, COLLISION or TIMEOUT."""
        return self.out.outcome

    @property
    def goal_obs(self) -> np.ndarray:
        """(N, 2) distance (m) and bearing (rad) of each slot's current goal."""
        return self.out.goal_obs

    # -- views --------------------------------------------------------------------
    @property
    def terminated(self) -> np.ndarray:
        return (self.outcome == K.SUCCESS) | (self.outcome == K.COLLISION)

    @property
    def truncated(self) -> np.ndarray:
        return self.outcome == K.TIMEOUT

    def info(self, i: int) -> dict[str, Any]:
        """The info dict of slot ``i`` (single env)."""
        robot, st, out = self.sim.state, self.state, self.out
        min_range = float(robot.min_range[i])
        info: dict[str, Any] = dict(zip(_TERM_KEYS, out.terms[i].tolist(), strict=True))
        info["pose"] = robot.pose[i].copy()
        info["outcome"] = K.OUTCOMES[out.outcome[i]]
        info["goals_reached"] = int(st.goal_index[i])
        info["min_range"] = min_range
        info["clearance"] = float(robot.clearance[i])
        info["danger"] = min_range < self.task.c_danger
        info["steps"] = int(st.steps[i])
        info["path_length"] = float(st.path_length[i])
        info["is_success"] = bool(self._is_success(np.asarray([info["outcome"]]))[0])
        return info

    def _is_success(self, outcome: np.ndarray) -> np.ndarray:
        """SB3's ``is_success``, valid at episode end: every goal reached, or, for the
        avoidance task, survived (no collision up to the step cap)."""
        if self.mode == K.MODE_AVOID:
            return outcome != "collision"
        return outcome == "success"

    def batch_info(self) -> dict[str, Any]:
        """Per-slot info arrays (vector env); copies, safe to keep."""
        sim = self.sim
        min_range = sim.min_range.copy()
        info: dict[str, Any] = {
            "pose": sim.pose.copy(),
            "outcome": np.asarray(K.OUTCOMES)[self.outcome],
            "goals_reached": self.goal_index.copy(),
            "min_range": min_range,
            "clearance": sim.clearance.copy(),
            "danger": min_range < self.task.c_danger,
            "steps": self.steps.copy(),
            "path_length": self.path_length.copy(),
        }
        info["is_success"] = self._is_success(info["outcome"])
        for k, name in enumerate(K.TERM_NAMES):
            info[f"reward_{name}"] = self.terms[:, k].copy()
        return info
