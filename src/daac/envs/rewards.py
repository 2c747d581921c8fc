"""The paper's reward functions, one each, named after their equations.

They are numba-compiled scalar functions so the fused env kernel calls them
per robot; they are plain callables from Python too.
"""

from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True, nogil=True)
def reward_eq10(
    d_prev: float, d_now: float, c_reach: float, r_reach: float, c_p: float, c_t: float
) -> float:
    """Eq. (10), goal reaching: R_reach once within c_reach of the goal, else
    c_p * (progress towards the goal) - c_t. The reach test uses the distance
    after the move (the step that arrives is the step that is paid)."""
    if d_now <= c_reach:
        return r_reach
    return c_p * (d_prev - d_now) - c_t


@nb.njit(cache=True, nogil=True)
def reward_eq12(
    crashed: bool,
    v: float,
    w: float,
    dt: float,
    r_crash: float,
    c_t: float,
    motion_weight: float = 1.0,
) -> float:
    """Eq. (12), obstacle avoidance: R_crash on a crash, else v cos(w) dt - c_t
    (fast and straight is rewarded; every step costs c_t). ``motion_weight`` scales
    the motion term (not in the paper, whose weight is 1; ``TaskConfig.motion_weight``)."""
    if crashed:
        return r_crash
    return motion_weight * v * math.cos(w) * dt - c_t


@nb.njit(cache=True, nogil=True)
def reward_navigation(
    d_prev: float,
    d_now: float,
    crashed: bool,
    c_reach: float,
    r_reach: float,
    c_p: float,
    c_t: float,
    r_crash: float,
) -> float:
    """Combined reward of the single "double-task" agent (our baseline, not a paper
    equation): eq. (10) towards the current goal plus eq. (12)'s crash term."""
    r = reward_eq10(d_prev, d_now, c_reach, r_reach, c_p, c_t)
    if crashed:
        r += r_crash
    return r
