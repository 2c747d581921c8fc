"""The fused env kernel: kinematics, collision, scan, reward and termination for N robots.

Task state lives in two packed arrays so the call stays cheap:
``ist`` (N, 4) int64 = goal index, goal count, episode steps, steps on this goal;
``fst`` (N, 3) float64 = distance to the current goal before the step, path
length so far (m), episode return so far.
Outputs: reward (N,), terms (N, 5) = progress, time, reach, crash, velocity
(the reward's parts), outcome (N,) int8 (0 running, 1 success, 2 collision,
3 timeout), goal_obs (N, 2) = (distance, bearing) of the current goal.
"""

from __future__ import annotations

import math

import numba as nb

from daac.envs.rewards import reward_eq10, reward_eq12
from daac.sim.kernels import move_and_sense

MODE_GOAL, MODE_AVOID, MODE_NAV = 0, 1, 2
RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOMES = ("running", "success", "collision", "timeout")
TERM_NAMES = ("progress", "time", "reach", "crash", "velocity")
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@nb.njit(**_JIT)
def goal_polar(x: float, y: float, yaw: float, gx: float, gy: float) -> tuple[float, float]:
    """Distance and bearing (robot frame, (-pi, pi]) of a goal."""
    dx = gx - x
    dy = gy - y
    a = math.atan2(dy, dx) - yaw
    return math.sqrt(dx * dx + dy * dy), math.atan2(math.sin(a), math.cos(a))


@nb.njit(**_JIT)
def refresh_goal_obs(idx, pose, goals, ist, fst, goal_obs):
    """After a reset: distance/bearing of each slot's current goal, and d_prev."""
    for j in range(idx.shape[0]):
        i = idx[j]
        if ist[i, 1] == 0:
            goal_obs[i, 0] = 0.0
            goal_obs[i, 1] = 0.0
            fst[i, 0] = 0.0
            continue
        g = min(ist[i, 0], ist[i, 1] - 1)
        d, phi = goal_polar(pose[i, 0], pose[i, 1], pose[i, 2], goals[i, g, 0], goals[i, g, 1])
        goal_obs[i, 0] = d
        goal_obs[i, 1] = phi
        fst[i, 0] = d


@nb.njit(**_JIT)
def task_step_one(
    i,
    mode,
    actions,
    action_table,
    dt,
    radius,
    pose,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    clearance,
    goals,
    ist,
    fst,
    params,
    max_steps,
    reward,
    terms,
    outcome,
    goal_obs,
) -> None:
    """Robot ``i``: move, sense, pay the task's reward, decide its outcome."""
    c_reach = params[0]
    r_reach = params[1]
    c_p = params[2]
    c_t_goal = params[3]
    r_crash = params[4]
    c_t_avoid = params[5]
    a = actions[i]
    px = pose[i, 0]
    py = pose[i, 1]
    c = move_and_sense(
        i,
        a,
        action_table,
        dt,
        radius,
        pose,
        segs,
        nseg,
        circs,
        ncirc,
        use_grid,
        occ,
        gmeta,
        beams,
        range_max,
        range_min,
        noise_std,
        noise_table,
        noise_off[i],
        scan,
        true_scan,
    )
    clearance[i] = c
    crashed = c <= 0.0
    if params[7] > 0.0:  # TaskConfig.crash_range: a beam closer than this is a crash too
        for b in range(true_scan.shape[1]):
            if true_scan[i, b] < params[7]:
                crashed = True
                break
    ist[i, 2] += 1
    ist[i, 3] += 1
    for k in range(5):
        terms[i, k] = 0.0
    v = action_table[a, 0]
    w = action_table[a, 1]
    out = RUNNING
    r = 0.0
    if mode == MODE_AVOID:
        r = reward_eq12(crashed, v, w, dt, r_crash, c_t_avoid)
        if crashed:
            terms[i, 3] = r_crash
        else:
            terms[i, 4] = v * math.cos(w) * dt
            terms[i, 1] = -c_t_avoid
    if mode != MODE_AVOID and ist[i, 0] < ist[i, 1]:
        g = ist[i, 0]
        d, phi = goal_polar(pose[i, 0], pose[i, 1], pose[i, 2], goals[i, g, 0], goals[i, g, 1])
        r = reward_eq10(fst[i, 0], d, c_reach, r_reach, c_p, c_t_goal)
        if d <= c_reach:
            terms[i, 2] = r_reach
            ist[i, 0] += 1
            ist[i, 3] = 0
            if ist[i, 0] >= ist[i, 1]:
                out = SUCCESS
            else:
                g = ist[i, 0]
                d, phi = goal_polar(
                    pose[i, 0], pose[i, 1], pose[i, 2], goals[i, g, 0], goals[i, g, 1]
                )
        else:
            terms[i, 0] = c_p * (fst[i, 0] - d)
            terms[i, 1] = -c_t_goal
        fst[i, 0] = d
        goal_obs[i, 0] = d
        goal_obs[i, 1] = phi
        if mode == MODE_NAV and crashed:
            r += r_crash
            terms[i, 3] = r_crash
    if crashed:
        out = COLLISION
    elif out == RUNNING and ist[i, 3] >= max_steps:
        out = TIMEOUT
    reward[i] = r
    outcome[i] = out
    fst[i, 1] += math.sqrt((pose[i, 0] - px) ** 2 + (pose[i, 1] - py) ** 2)
    fst[i, 2] += r


@nb.njit(**_JIT)
def task_step_serial(
    mode,
    actions,
    action_table,
    dt,
    radius,
    pose,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    clearance,
    goals,
    ist,
    fst,
    params,
    max_steps,
    reward,
    terms,
    outcome,
    goal_obs,
) -> None:
    """All robots in turn (small batches: no thread start-up)."""
    for i in range(pose.shape[0]):
        task_step_one(
            i,
            mode,
            actions,
            action_table,
            dt,
            radius,
            pose,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            beams,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off,
            scan,
            true_scan,
            clearance,
            goals,
            ist,
            fst,
            params,
            max_steps,
            reward,
            terms,
            outcome,
            goal_obs,
        )


@nb.njit(parallel=True, **_JIT)
def task_step_parallel(
    mode,
    actions,
    action_table,
    dt,
    radius,
    pose,
    segs,
    nseg,
    circs,
    ncirc,
    use_grid,
    occ,
    gmeta,
    beams,
    range_max,
    range_min,
    noise_std,
    noise_table,
    noise_off,
    scan,
    true_scan,
    clearance,
    goals,
    ist,
    fst,
    params,
    max_steps,
    reward,
    terms,
    outcome,
    goal_obs,
) -> None:
    """All robots, spread over numba's threads."""
    for i in nb.prange(pose.shape[0]):
        task_step_one(
            i,
            mode,
            actions,
            action_table,
            dt,
            radius,
            pose,
            segs,
            nseg,
            circs,
            ncirc,
            use_grid,
            occ,
            gmeta,
            beams,
            range_max,
            range_min,
            noise_std,
            noise_table,
            noise_off,
            scan,
            true_scan,
            clearance,
            goals,
            ist,
            fst,
            params,
            max_steps,
            reward,
            terms,
            outcome,
            goal_obs,
        )
