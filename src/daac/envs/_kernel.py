"""The fused env kernel: kinematics, collision, scan, reward and termination for N robots.

Besides the sim's structures (``daac.sim.kernels.state``) it takes three of its own:
:class:`TaskParams` (which task, its reward constants and step cap),
:class:`TaskState` (goals and per-robot counters) and :class:`TaskOutputs`
(what one step produced). As in the sim, the entry kernels take them as plain
tuples (``*_t``) in field order and name them on their first lines.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from daac.envs.config import TaskConfig
from daac.envs.rewards import reward_eq10, reward_eq12, reward_navigation
from daac.sim.kernels.state import BodyParams, LidarParams, RobotState, WorldSlots
from daac.sim.kernels.step import move_and_sense

MODE_GOAL, MODE_AVOID, MODE_NAV = 0, 1, 2
RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOMES = ("running", "success", "collision", "timeout")
TERM_NAMES = ("progress", "time", "reach", "crash", "velocity")
PROGRESS, TIME, REACH, CRASH, VELOCITY = range(5)  # columns of TaskOutputs.terms
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


class TaskParams(NamedTuple):
    """Which task (``mode``), the constants of its reward and its step cap."""

    mode: int  # MODE_GOAL, MODE_AVOID or MODE_NAV
    c_reach: float  # eq. (10)
    r_reach: float  # eq. (10)
    c_p: float  # eq. (10)
    c_t_goal: float  # eq. (10)
    r_crash: float  # eq. (12)
    c_t_avoid: float  # eq. (12)
    motion_weight: float  # eq. (12)'s motion term weight (TaskConfig.motion_weight)
    crash_range: float  # TaskConfig.crash_range: a beam closer than this is a crash too
    max_steps: int  # steps per episode (goal/avoid) or per goal (navigation)

    @classmethod
    def from_config(cls, mode: int, task: TaskConfig, max_steps: int) -> TaskParams:
        return cls(
            mode=int(mode),
            c_reach=float(task.c_reach),
            r_reach=float(task.r_reach),
            c_p=float(task.c_p),
            c_t_goal=float(task.c_t_goal),
            r_crash=float(task.r_crash),
            c_t_avoid=float(task.c_t_avoid),
            motion_weight=float(task.motion_weight),
            crash_range=float(task.crash_range),
            max_steps=int(max_steps),
        )


class TaskState(NamedTuple):
    """Goals and counters of N robots' episodes (what ``TaskCore`` exposes by name)."""

    goals: np.ndarray  # (N, K, 2) float64: each slot's goal list, zero-padded
    goal_index: np.ndarray  # (N,) int64: goals reached so far = the current goal's index
    goal_count: np.ndarray  # (N,) int64: goals in this episode
    steps: np.ndarray  # (N,) int64: steps this episode
    goal_steps: np.ndarray  # (N,) int64: steps since the last goal was reached
    d_prev: np.ndarray  # (N,) float64: distance to the current goal before the step, m
    path_length: np.ndarray  # (N,) float64: distance driven this episode, m
    episode_return: np.ndarray  # (N,) float64: rewards summed this episode

    @classmethod
    def zeros(cls, num: int, max_goals: int) -> TaskState:
        return cls(
            goals=np.zeros((num, max_goals, 2)),
            goal_index=np.zeros(num, dtype=np.int64),
            goal_count=np.zeros(num, dtype=np.int64),
            steps=np.zeros(num, dtype=np.int64),
            goal_steps=np.zeros(num, dtype=np.int64),
            d_prev=np.zeros(num),
            path_length=np.zeros(num),
            episode_return=np.zeros(num),
        )


class TaskOutputs(NamedTuple):
    """What the last step produced for each robot."""

    reward: np.ndarray  # (N,) float64
    terms: np.ndarray  # (N, 5) float64: the reward's parts, columns TERM_NAMES
    outcome: np.ndarray  # (N,) int8: RUNNING, SUCCESS, COLLISION or TIMEOUT
    goal_obs: np.ndarray  # (N, 2) float64: distance (m) and bearing (rad) of the current goal

    @classmethod
    def zeros(cls, num: int) -> TaskOutputs:
        return cls(
            reward=np.zeros(num),
            terms=np.zeros((num, len(TERM_NAMES))),
            outcome=np.zeros(num, dtype=np.int8),
            goal_obs=np.zeros((num, 2)),
        )


@nb.njit(**_JIT)
def goal_polar(x: float, y: float, yaw: float, gx: float, gy: float) -> tuple[float, float]:
    """Distance and bearing (robot frame, (-pi, pi]) of a goal."""
    dx = gx - x
    dy = gy - y
    a = math.atan2(dy, dx) - yaw
    return math.sqrt(dx * dx + dy * dy), math.atan2(math.sin(a), math.cos(a))


@nb.njit(**_JIT)
def _current_goal_polar(i: int, pose: np.ndarray, task: TaskState) -> tuple[float, float]:
    g = task.goal_index[i]
    return goal_polar(pose[i, 0], pose[i, 1], pose[i, 2], task.goals[i, g, 0], task.goals[i, g, 1])


@nb.njit(**_JIT)
def refresh_goal_obs(idx, pose, task_t, out_t) -> None:
    """After a reset: distance/bearing of each slot's current goal, and d_prev."""
    task = TaskState(*task_t)
    out = TaskOutputs(*out_t)
    for j in range(idx.shape[0]):
        i = idx[j]
        if task.goal_count[i] == 0:
            out.goal_obs[i, 0] = 0.0
            out.goal_obs[i, 1] = 0.0
            task.d_prev[i] = 0.0
            continue
        g = min(task.goal_index[i], task.goal_count[i] - 1)
        d, phi = goal_polar(
            pose[i, 0], pose[i, 1], pose[i, 2], task.goals[i, g, 0], task.goals[i, g, 1]
        )
        out.goal_obs[i, 0] = d
        out.goal_obs[i, 1] = phi
        task.d_prev[i] = d


@nb.njit(**_JIT)
def task_step_one(
    i: int,
    actions: np.ndarray,
    noise_off: np.ndarray,
    p: TaskParams,
    body: BodyParams,
    robot: RobotState,
    world: WorldSlots,
    lidar: LidarParams,
    task: TaskState,
    out: TaskOutputs,
) -> None:
    """Robot ``i``: move, sense, pay the task's reward, decide its outcome."""
    pose = robot.pose
    terms = out.terms
    a = actions[i]
    px = pose[i, 0]
    py = pose[i, 1]
    c = move_and_sense(i, a, body, robot, world, lidar, noise_off[i])
    robot.clearance[i] = c
    crashed = c <= 0.0
    if p.crash_range > 0.0:  # a beam closer than crash_range is a crash too
        for b in range(robot.true_scan.shape[1]):
            if robot.true_scan[i, b] < p.crash_range:
                crashed = True
                break
    task.steps[i] += 1
    task.goal_steps[i] += 1
    for k in range(terms.shape[1]):
        terms[i, k] = 0.0
    v = body.action_table[a, 0]
    w = body.action_table[a, 1]
    dt = body.dt
    outcome = RUNNING
    r = 0.0
    if p.mode == MODE_AVOID:
        r = reward_eq12(crashed, v, w, dt, p.r_crash, p.c_t_avoid, p.motion_weight)
        if crashed:
            terms[i, CRASH] = p.r_crash
        else:
            terms[i, VELOCITY] = p.motion_weight * v * math.cos(w) * dt
            terms[i, TIME] = -p.c_t_avoid
    if p.mode != MODE_AVOID and task.goal_index[i] < task.goal_count[i]:
        d, phi = _current_goal_polar(i, pose, task)
        d_prev = task.d_prev[i]
        if p.mode == MODE_NAV:
            r = reward_navigation(
                d_prev, d, crashed, p.c_reach, p.r_reach, p.c_p, p.c_t_goal, p.r_crash
            )
        else:
            r = reward_eq10(d_prev, d, p.c_reach, p.r_reach, p.c_p, p.c_t_goal)
        if d <= p.c_reach:
            terms[i, REACH] = p.r_reach
            task.goal_index[i] += 1
            task.goal_steps[i] = 0
            if task.goal_index[i] >= task.goal_count[i]:
                outcome = SUCCESS
            else:
                d, phi = _current_goal_polar(i, pose, task)
        else:
            terms[i, PROGRESS] = p.c_p * (d_prev - d)
            terms[i, TIME] = -p.c_t_goal
        task.d_prev[i] = d
        out.goal_obs[i, 0] = d
        out.goal_obs[i, 1] = phi
        if p.mode == MODE_NAV and crashed:
            terms[i, CRASH] = p.r_crash
    if crashed:
        outcome = COLLISION
    elif outcome == RUNNING and task.goal_steps[i] >= p.max_steps:
        outcome = TIMEOUT
    out.reward[i] = r
    out.outcome[i] = outcome
    task.path_length[i] += math.sqrt((pose[i, 0] - px) ** 2 + (pose[i, 1] - py) ** 2)
    task.episode_return[i] += r


@nb.njit(**_JIT)
def task_step_serial(
    actions, noise_off, params_t, body_t, robot_t, world_t, lidar_t, task_t, out_t
) -> None:
    """All robots in turn (small batches: no thread start-up)."""
    p = TaskParams(*params_t)
    body = BodyParams(*body_t)
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    task = TaskState(*task_t)
    out = TaskOutputs(*out_t)
    for i in range(robot.pose.shape[0]):
        task_step_one(i, actions, noise_off, p, body, robot, world, lidar, task, out)


@nb.njit(parallel=True, **_JIT)
def task_step_parallel(
    actions, noise_off, params_t, body_t, robot_t, world_t, lidar_t, task_t, out_t
) -> None:
    """All robots, spread over numba's threads."""
    p = TaskParams(*params_t)
    body = BodyParams(*body_t)
    robot = RobotState(*robot_t)
    world = WorldSlots(*world_t)
    lidar = LidarParams(*lidar_t)
    task = TaskState(*task_t)
    out = TaskOutputs(*out_t)
    for i in nb.prange(robot.pose.shape[0]):
        task_step_one(i, actions, noise_off, p, body, robot, world, lidar, task, out)
