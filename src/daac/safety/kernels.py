"""The shield's numba kernels: the tier-1 / tier-2 checks and the fallback over a batch.

:class:`daac.safety.shield.Shield` precomputes each action's paths (the step, the
escape legs, the sharpest turn's ring) in the robot frame; :func:`shield_kernel`
moves the scan's returns into that frame once per robot and checks them (the tiers
and the fallback are described in :mod:`daac.safety.shield`). Compiled, torch-free.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True, inline="always")
def _near2(px, py, ox, oy, m):  # pragma: no cover - compiled
    """Squared distance from (px, py) to the nearest of the first m points."""
    best = np.inf
    for j in range(m):
        dx = px - ox[j]
        dy = py - oy[j]
        best = min(best, dx * dx + dy * dy)
    return best


@nb.njit(cache=True, nogil=True, inline="always")
def _ring(cx, cy, rr, ox, oy, m):  # pragma: no cover - compiled
    """Distance from the circle of centre (cx, cy), radius rr to the nearest of m points."""
    best = np.inf
    for j in range(m):
        best = min(best, abs(math.hypot(ox[j] - cx, oy[j] - cy) - rr))
    return best


@nb.njit(cache=True, nogil=True)
def _berth(a, first, pre, pre_j, pre_n, cen, ring_r, can_stay, radius, ox, oy, m, stop_at, floor):
    """The best smallest clearance (m) of action a's step followed by one of its escapes.

    Returns (berth, p, j, e): the escape is the first leg p held j steps, then
    circle e. Returns as soon as an escape beats ``stop_at``; paths that cannot
    beat ``floor`` or the best so far are cut short (so below those the value
    is a bound, not exact).
    """  # pragma: no cover - compiled
    d2 = np.inf
    for s in range(first.shape[1]):
        d2 = min(d2, _near2(first[a, s, 0], first[a, s, 1], ox, oy, m))
    c_step = math.sqrt(d2) - radius
    if can_stay:
        return c_step, -1, 0, -1
    n_esc = ring_r.shape[0]
    if n_esc == 0:  # no escape: never allowed; the fallback weighs the step alone
        return (c_step if floor == -np.inf else -np.inf), -1, 0, -1
    if c_step <= floor:
        return c_step, -1, 0, -1
    best, bp, bj, be = -np.inf, -1, 0, -1
    for e in range(n_esc):  # the circle straight from the step's end
        c = _ring(cen[a, 0, 0, e, 0], cen[a, 0, 0, e, 1], ring_r[e], ox, oy, m)
        c = min(c_step, c - radius)
        if c > best:
            best, bp, bj, be = c, 0, 0, e
        if best > stop_at:
            return best, bp, bj, be
    for p in range(pre.shape[1]):  # a first leg of p, then a circle
        cp = c_step
        for s in range(pre_n[p]):
            cp = min(cp, math.sqrt(_near2(pre[a, p, s, 0], pre[a, p, s, 1], ox, oy, m)) - radius)
            if cp <= best or cp <= floor:
                break
            j = pre_j[p, s]
            if j > 0:
                for e in range(n_esc):
                    c = _ring(cen[a, p, j, e, 0], cen[a, p, j, e, 1], ring_r[e], ox, oy, m)
                    c = min(cp, c - radius)
                    if c > best:
                        best, bp, bj, be = c, p, j, e
                    if best > stop_at:
                        return best, bp, bj, be
    return best, bp, bj, be


@nb.njit(cache=True, nogil=True)
def _plan_berth(a, p, j, e, first, pre, pre_j, pre_n, cen, ring_r, radius, ox, oy, m):
    """The smallest clearance (m) of action a's step, then p held j steps, then circle e."""
    d2 = np.inf
    for s in range(first.shape[1]):
        d2 = min(d2, _near2(first[a, s, 0], first[a, s, 1], ox, oy, m))
    if j > 0:
        for s in range(pre_n[p]):
            d2 = min(d2, _near2(pre[a, p, s, 0], pre[a, p, s, 1], ox, oy, m))
            if pre_j[p, s] == j:
                break
    c = math.sqrt(d2) - radius
    return min(c, _ring(cen[a, p, j, e, 0], cen[a, p, j, e, 1], ring_r[e], ox, oy, m) - radius)


@nb.njit(cache=True, nogil=True)
def _turn_ttc(a, first, t1, cont, t2, never, safe2, ox, oy, m):
    """Tier 2: how long action a's step and its better sharpest turn stay ``safe2`` clear.

    ``never`` if the step and one turn held for the horizon are clear.
    """  # pragma: no cover - compiled
    for s in range(first.shape[1]):
        if _near2(first[a, s, 0], first[a, s, 1], ox, oy, m) <= safe2:
            return t1[a, s]
    t = 0.0
    for e in range(cont.shape[1]):
        te = never
        for s in range(cont.shape[2]):
            if _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, m) <= safe2:
                te = t2[e, s]
                break
        t = max(t, te)
        if t == never:
            break
    return t


@nb.njit(cache=True, nogil=True)
def _fallback_score(a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, m):
    """(time to contact, berth) of action a's path: its step, then its better sharpest turn.

    Time to contact: when the disc first touches a point (``never`` if it
    does not within the horizon). Berth: the smallest clearance (m) over the
    step and the first ``near_s`` samples of the turn. The better turn is
    the one with the later contact, then the wider berth.
    """  # pragma: no cover - compiled
    hit2 = radius * radius
    d_step = np.inf
    for s in range(first.shape[1]):
        d = _near2(first[a, s, 0], first[a, s, 1], ox, oy, m)
        d_step = min(d_step, d)
        if d <= hit2:
            return t1[a, s], math.sqrt(d_step) - radius
    if can_stay or cont.shape[1] == 0:
        return never, math.sqrt(d_step) - radius
    best_t, best_d = -1.0, -1.0
    for e in range(cont.shape[1]):
        te, de = never, d_step
        for s in range(cont.shape[2]):
            d = _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, m)
            if s < near_s:
                de = min(de, d)
            if d <= hit2:
                te = t2[e, s]
                break
        if te > best_t or (te == best_t and de > best_d):
            best_t, best_d = te, de
    return best_t, math.sqrt(best_d) - radius


@nb.njit(cache=True, nogil=True, inline="always")
def _shift(plan, i, a, p, j, e, esc_act):  # pragma: no cover - compiled
    """Robot i runs action a with escape (p, j, e): what is left of the escape is its plan."""
    if j > 0:
        plan[i, 0], plan[i, 1], plan[i, 2], plan[i, 3] = p, p, j - 1, e
    else:  # on the circle: its own action, the same circle from the next pose
        plan[i, 0], plan[i, 1], plan[i, 2], plan[i, 3] = esc_act[e], esc_act[e], 0, e


@nb.njit(cache=True, nogil=True)
def shield_kernel(
    scan, cos, sin, range_max, reach, first, pre, pre_j, pre_n, cen, ring_r,
    t1, cont, t2, never, near_s, can_stay, radius, margin, keep, tol, esc_act, plan, proposed, rank,
    has_rank, vw, action, allowed, berth, tier,
):  # fmt: skip  # pragma: no cover - compiled
    """Check every action of every robot and pick the one that runs (see :class:`Shield`)."""
    n, beams = scan.shape
    k = first.shape[0]
    ox = np.empty(beams)
    oy = np.empty(beams)
    score = np.empty(k)
    hit = np.empty(k)
    esc = np.empty((k, 3), dtype=np.int64)  # each action's tier-1 escape (p, j, e)
    safe2 = (radius + margin) ** 2
    for i in range(n):
        m = 0
        for b in range(beams):  # the returns that can matter
            rr = scan[i, b]
            if np.isfinite(rr) and rr < range_max and rr <= reach:
                ox[m] = rr * cos[b]
                oy[m] = rr * sin[b]
                m += 1
        any_ok = False
        for a in range(k):  # tier 1: safe for ever
            c, ep, ej, ee = _berth(a, first, pre, pre_j, pre_n, cen, ring_r, can_stay, radius,
                                   ox, oy, m, margin, margin)  # fmt: skip
            berth[i, a] = c
            esc[a, 0], esc[a, 1], esc[a, 2] = ep, ej, ee
            allowed[i, a] = c > margin
            any_ok = any_ok or c > margin
        tier[i] = 1
        pa, pp, pj, pe = plan[i, 0], plan[i, 1], plan[i, 2], plan[i, 3]
        plan[i, 0] = -1
        if not any_ok and pa >= 0:  # tier 2: the last tier-1 escape, while it stays > keep clear
            tier[i] = 2
            c = _plan_berth(pa, pp, pj, pe, first, pre, pre_j, pre_n, cen, ring_r, radius,
                            ox, oy, m)  # fmt: skip
            for a in range(k):
                allowed[i, a] = a == pa and c > keep
            if c > keep:
                any_ok = True
                action[i] = pa
                _shift(plan, i, pa, pp, pj, pe, esc_act)
                continue
        if not any_ok and not can_stay:  # tier 3: clear for the horizon
            tier[i] = 3
            for a in range(k):
                ok = _turn_ttc(a, first, t1, cont, t2, never, safe2, ox, oy, m) == never
                allowed[i, a] = ok
                any_ok = any_ok or ok
        if not any_ok:
            tier[i] = 0
        p = proposed[i]
        if allowed[i, p]:
            action[i] = p
            if tier[i] == 1 and not can_stay:
                _shift(plan, i, p, esc[p, 0], esc[p, 1], esc[p, 2], esc_act)
            continue
        # the allowed actions; if none, those whose path (step, then better turn) touches
        # a point latest and, among those, keeps the widest berth (within ``tol``)
        tl = 0.0
        if any_ok:
            for a in range(k):
                score[a] = 1.0 if allowed[i, a] else 0.0
        else:
            tl = tol
            t_max = -1.0
            for a in range(k):
                hit[a], score[a] = _fallback_score(
                    a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, m
                )
                t_max = max(t_max, hit[a])
            for a in range(k):
                if hit[a] < t_max:
                    score[a] = -np.inf
        s_best = -np.inf
        for a in range(k):
            s_best = max(s_best, score[a])
        if score[p] >= s_best - tl:
            action[i] = p
            continue
        pick = -1
        for a in range(k):
            if score[a] < s_best - tl:
                continue
            if pick < 0:
                pick = a
            elif has_rank:
                if rank[i, a] > rank[i, pick] or (
                    np.isnan(rank[i, pick]) and not np.isnan(rank[i, a])
                ):
                    pick = a
            else:
                da = (vw[a, 0] - vw[p, 0]) ** 2 + (vw[a, 1] - vw[p, 1]) ** 2
                dp = (vw[pick, 0] - vw[p, 0]) ** 2 + (vw[pick, 1] - vw[p, 1]) ** 2
                if da < dp:
                    pick = a
        action[i] = pick
        if tier[i] == 1 and not can_stay:
            _shift(plan, i, pick, esc[pick, 0], esc[pick, 1], esc[pick, 2], esc_act)
