"""The shield's numba kernels: the tier-1 / tier-2 checks and the fallback over a batch.

:class:`daac.safety.shield.Shield` precomputes each action's paths (the step, the
escape legs, the sharpest turn's ring) in the robot frame; :func:`shield_kernel`
moves the scan's returns into that frame once per robot and checks them (the tiers
and the fallback are described in :mod:`daac.safety.shield`). Where the policy's pick
is forbidden, the kernel also orders the recovery actions (:func:`recovery_row`, the
one implementation :class:`daac.safety.recovery.RecoveryRank` shows too) and keeps
each robot's held turn (:func:`recovery_held`). Compiled, torch-free.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True, inline="always")
def _near2(px, py, ox, oy, dx, dy, m):  # pragma: no cover - compiled
    """Squared distance from (px, py) to the nearest of the first m obstacle elements.

    Element j is the segment from (ox, oy) to (ox + dx, oy + dy); a point where
    dx = dy = 0.
    """
    best = np.inf
    for j in range(m):
        ex = px - ox[j]
        ey = py - oy[j]
        sx, sy = dx[j], dy[j]
        if sx != 0.0 or sy != 0.0:
            t = min(1.0, max(0.0, (ex * sx + ey * sy) / (sx * sx + sy * sy)))
            ex -= t * sx
            ey -= t * sy
        best = min(best, ex * ex + ey * ey)
    return best


@nb.njit(cache=True, nogil=True, inline="always")
def _ring(cx, cy, rr, ox, oy, dx, dy, m):  # pragma: no cover - compiled
    """Distance from the circle of centre (cx, cy), radius rr to the nearest of m elements.

    Along a segment the distance to the centre runs continuously over
    [nearest, farther end], so the segment meets the circle iff rr lies in it.
    """
    best = np.inf
    for j in range(m):
        ex = ox[j] - cx
        ey = oy[j] - cy
        d0 = math.hypot(ex, ey)
        sx, sy = dx[j], dy[j]
        if sx == 0.0 and sy == 0.0:
            best = min(best, abs(d0 - rr))
            continue
        d1 = math.hypot(ex + sx, ey + sy)
        t = min(1.0, max(0.0, -(ex * sx + ey * sy) / (sx * sx + sy * sy)))
        dn = math.hypot(ex + t * sx, ey + t * sy)
        far = max(d0, d1)
        best = min(best, 0.0 if dn <= rr <= far else min(abs(dn - rr), abs(far - rr)))
    return best


@nb.njit(cache=True, nogil=True)
def _berth(
    a, first, pre, pre_j, pre_n, cen, ring_r, can_stay, radius, ox, oy, dx, dy, m, stop_at, floor
):
    """The best smallest clearance (m) of action a's step followed by one of its escapes.

    Returns (berth, p, j, e): the escape is the first leg p held j steps, then
    circle e. Returns as soon as an escape beats ``stop_at``; paths that cannot
    beat ``floor`` or the best so far are cut short (so below those the value
    is a bound, not exact).
    """  # pragma: no cover - compiled
    d2 = np.inf
    for s in range(first.shape[1]):
        d2 = min(d2, _near2(first[a, s, 0], first[a, s, 1], ox, oy, dx, dy, m))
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
        c = _ring(cen[a, 0, 0, e, 0], cen[a, 0, 0, e, 1], ring_r[e], ox, oy, dx, dy, m)
        c = min(c_step, c - radius)
        if c > best:
            best, bp, bj, be = c, 0, 0, e
        if best > stop_at:
            return best, bp, bj, be
    for p in range(pre.shape[1]):  # a first leg of p, then a circle
        cp = c_step
        for s in range(pre_n[p]):
            d2 = _near2(pre[a, p, s, 0], pre[a, p, s, 1], ox, oy, dx, dy, m)
            cp = min(cp, math.sqrt(d2) - radius)
            if cp <= best or cp <= floor:
                break
            j = pre_j[p, s]
            if j > 0:
                for e in range(n_esc):
                    c = _ring(cen[a, p, j, e, 0], cen[a, p, j, e, 1], ring_r[e], ox, oy, dx, dy, m)
                    c = min(cp, c - radius)
                    if c > best:
                        best, bp, bj, be = c, p, j, e
                    if best > stop_at:
                        return best, bp, bj, be
    return best, bp, bj, be


@nb.njit(cache=True, nogil=True)
def _plan_berth(a, p, j, e, first, pre, pre_j, pre_n, cen, ring_r, radius, ox, oy, dx, dy, m):
    """The smallest clearance (m) of action a's step, then p held j steps, then circle e."""
    d2 = np.inf
    for s in range(first.shape[1]):
        d2 = min(d2, _near2(first[a, s, 0], first[a, s, 1], ox, oy, dx, dy, m))
    if j > 0:
        for s in range(pre_n[p]):
            d2 = min(d2, _near2(pre[a, p, s, 0], pre[a, p, s, 1], ox, oy, dx, dy, m))
            if pre_j[p, s] == j:
                break
    c = math.sqrt(d2) - radius
    ring = _ring(cen[a, p, j, e, 0], cen[a, p, j, e, 1], ring_r[e], ox, oy, dx, dy, m)
    return min(c, ring - radius)


@nb.njit(cache=True, nogil=True)
def _turn_ttc(a, first, t1, cont, t2, never, safe2, ox, oy, dx, dy, m):
    """Tier 2: how long action a's step and its better sharpest turn stay ``safe2`` clear.

    ``never`` if the step and one turn held for the horizon are clear.
    """  # pragma: no cover - compiled
    for s in range(first.shape[1]):
        if _near2(first[a, s, 0], first[a, s, 1], ox, oy, dx, dy, m) <= safe2:
            return t1[a, s]
    t = 0.0
    for e in range(cont.shape[1]):
        te = never
        for s in range(cont.shape[2]):
            if _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, dx, dy, m) <= safe2:
                te = t2[e, s]
                break
        t = max(t, te)
        if t == never:
            break
    return t


@nb.njit(cache=True, nogil=True)
def _fallback_score(a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, dx, dy, m):
    """(time to contact, berth) of action a's path: its step, then its better sharpest turn.

    Time to contact: when the disc first touches a point (``never`` if it
    does not within the horizon). Berth: the smallest clearance (m) over the
    step and the first ``near_s`` samples of the turn. The better turn is
    the one with the later contact, then the wider berth. With ``can_stay``
    there is no turn: an action that stays put gets ``never`` (a disc not in
    contact cannot come into contact by staying, even where the scan says it
    touches), a move whose step does not touch only its step's time, so where
    nothing keeps the margin the robot stops or turns in place.
    """  # pragma: no cover - compiled
    hit2 = radius * radius
    last = first.shape[1] - 1
    # staying put (v = 0: the step ends where it starts) cannot bring a disc that is not in
    # contact into contact, whatever a scan this close says (noise): with can_stay it wins
    stays = can_stay and first[a, last, 0] == 0.0 and first[a, last, 1] == 0.0
    d_step = np.inf
    for s in range(first.shape[1]):
        d = _near2(first[a, s, 0], first[a, s, 1], ox, oy, dx, dy, m)
        d_step = min(d_step, d)
        if d <= hit2 and not stays:
            return t1[a, s], math.sqrt(d_step) - radius
    if can_stay:  # a move whose step does not touch: only its step's time
        return (never if stays else t1[a, last]), math.sqrt(d_step) - radius
    if cont.shape[1] == 0:
        return never, math.sqrt(d_step) - radius
    best_t, best_d = -1.0, -1.0
    for e in range(cont.shape[1]):
        te, de = never, d_step
        for s in range(cont.shape[2]):
            d = _near2(cont[a, e, s, 0], cont[a, e, s, 1], ox, oy, dx, dy, m)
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
def _elements(scan, cos, sin, range_max, reach, link, shadow, ox, oy, dx, dy):  # pragma: no cover
    """The obstacle elements of one scan; returns how many.

    Points: the returns within ``reach`` (at or beyond ``range_max``, or not
    finite: nothing there). If ``link`` > 0, the scan as a polyline
    (``ShieldConfig.polyline``): two neighbouring returns closer than ``link``
    are one surface (the segment between them, which stands in for both
    points); otherwise the shadow behind the nearer one is closed along the
    farther beam, from the nearer range out to the farther return (or
    ``range_max``) but at most ``shadow`` metres beyond the nearer range, since
    what the nearer beam hit may reach anywhere between the two beams.
    """
    beams = scan.shape[0]
    m = 0
    covered_prev = False  # beam b is an end of the chord to beam b - 1
    for b in range(beams):
        rr = scan[b]
        hit = np.isfinite(rr) and rr < range_max
        covered_next = False
        if link > 0.0 and b + 1 < beams:
            r1 = scan[b + 1]
            h1 = np.isfinite(r1) and r1 < range_max
            if hit or h1:
                near, fb, far = rr, b + 1, r1  # the nearer range, the farther beam, its range
                if not hit or (h1 and r1 < rr):
                    near, fb, far = r1, b, rr
                if not (hit and h1):
                    far = range_max
                if near <= reach:
                    gx = r1 * cos[b + 1] - rr * cos[b]
                    gy = r1 * sin[b + 1] - rr * sin[b]
                    if hit and h1 and gx * gx + gy * gy < link * link:  # one surface
                        ox[m], oy[m], dx[m], dy[m] = rr * cos[b], rr * sin[b], gx, gy
                        covered_next = True
                    else:  # the shadow's edge, along the farther beam
                        far = min(far, near + shadow, reach)
                        ox[m], oy[m] = near * cos[fb], near * sin[fb]
                        dx[m], dy[m] = (far - near) * cos[fb], (far - near) * sin[fb]
                    m += 1
        if hit and rr <= reach and not (covered_prev or covered_next):
            ox[m], oy[m], dx[m], dy[m] = rr * cos[b], rr * sin[b], 0.0, 0.0
            m += 1
        covered_prev = covered_next
    return m


def unit_velocities(actions: np.ndarray) -> np.ndarray:
    """The (K, 2) table as (v / v_max, w / w_max): where the shield measures nearness."""
    acts = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
    vmax = max(float(np.abs(acts[:, 0]).max()), 1e-9)
    wmax = max(float(np.abs(acts[:, 1]).max()), 1e-9)
    return np.ascontiguousarray(acts / np.array([vmax, wmax]))


@nb.njit(cache=True, nogil=True, inline="always")
def _d2(vw, a, p):  # pragma: no cover - compiled
    """Squared distance of actions a and p in ``vw`` (:func:`unit_velocities`)."""
    return (vw[a, 0] - vw[p, 0]) ** 2 + (vw[a, 1] - vw[p, 1]) ** 2


@nb.njit(cache=True, nogil=True, inline="always")
def _max_nan(acc, x):  # pragma: no cover - compiled
    """max(acc, x), NaN if either is (as numpy's max)."""
    if np.isnan(acc) or np.isnan(x):
        return np.nan
    return max(acc, x)


@nb.njit(cache=True, nogil=True)
def recovery_row(q, has_q, p, kp, vw, turn, spin, stop, held, out):  # pragma: no cover
    """One robot's ranking ``out`` (K,) of its policy's kp actions and the K - kp recovery ones.

    Higher is better. ``out[:kp]`` is ``q[:kp]`` (the policy's ranking) or, without one
    (``has_q`` False), the shield's own rule: nearer the pick ``p`` in ``vw`` is better.
    The recovery actions rank below the worst finite policy rank (ten below it, or
    below -10): the in-place turn (``spin`` +1 left, -1 right) on the ``held`` side
    first, then the other turns, then any other extra action, ``stop`` last. With no
    held side (0), the side of the policy's best-ranked turning action (``turn`` +1
    left, -1 right), left where they tie (a NaN among the left turns: right).
    """
    left = -np.inf
    right = -np.inf
    low = np.inf
    for a in range(kp):
        x = q[a] if has_q else -_d2(vw, a, p)
        out[a] = x
        if turn[a] > 0.0:
            left = _max_nan(left, x)
        elif turn[a] < 0.0:
            right = _max_nan(right, x)
        if np.isfinite(x):
            low = min(low, x)
    side = held if held != 0.0 else (1.0 if left >= right else -1.0)
    floor = (low if np.isfinite(low) else 0.0) - 10.0
    for a in range(kp, out.shape[0]):
        order = 1.0 if spin[a] == 0.0 else (3.0 if spin[a] * side > 0.0 else 2.0)
        out[a] = floor - 4.0 + (0.0 if stop[a] else order)


@nb.njit(cache=True, nogil=True, inline="always")
def recovery_held(a, kp, spin, held):  # pragma: no cover - compiled
    """The held turn after action ``a`` ran: a policy action clears it (0), a recovery
    turn sets its own side, stop and any other extra action keep it."""
    if a < kp:
        return 0.0
    return spin[a] if spin[a] != 0.0 else held


@nb.njit(cache=True, nogil=True)
def recovery_ranks(q, has_q, proposed, kp, vw, turn, spin, stop, held, out):  # pragma: no cover
    """:func:`recovery_row` for each of N robots: ``out`` (N, K)."""
    for i in range(out.shape[0]):
        recovery_row(q[i], has_q, proposed[i], kp, vw, turn, spin, stop, held[i], out[i])


@nb.njit(cache=True, nogil=True)
def recovery_ran(actions, kp, spin, held):  # pragma: no cover - compiled
    """:func:`recovery_held` for each of N robots, ``held`` (N,) updated in place."""
    for i in range(actions.shape[0]):
        held[i] = recovery_held(actions[i], kp, spin, held[i])


@nb.njit(cache=True, nogil=True)
def shield_kernel(
    scan, cos, sin, range_max, reach, link, shadow, first, pre, pre_j, pre_n, cen, ring_r,
    t1, cont, t2, never, near_s, can_stay, radius, margin, keep, hold, tol, esc_act, plan, proposed,
    rank, has_rank, nearest, vw, kp, turn, spin, stop, held, action, allowed, berth, tier,
):  # fmt: skip  # pragma: no cover - compiled
    """Check every action of every robot and pick the one that runs (see :class:`Shield`).

    ``plan[i, 4]`` = 1: robot i is *held*: tier 1 needs ``margin + hold``. With
    ``can_stay`` and ``hold`` > 0, a decision that allows nothing (tier 0) holds the
    robot, and it stays held while the action that runs stays put (v = 0: stop, turn in
    place), since its next scan is a redraw from the same place; an action that moves
    ends the hold.

    ``kp`` < K: actions kp.. are recovery actions (:func:`recovery_row` ranks them from
    ``rank`` (N, kp), ``turn``, ``spin``, ``stop`` and each robot's ``held`` turn, which
    :func:`recovery_held` then updates in place); kp = K: none, ``rank`` (N, K).
    """
    n, beams = scan.shape
    k = first.shape[0]
    ox = np.empty(2 * beams)
    oy = np.empty(2 * beams)
    dx = np.zeros(2 * beams)
    dy = np.zeros(2 * beams)
    score = np.empty(k)
    hit = np.empty(k)
    esc = np.empty((k, 3), dtype=np.int64)  # each action's tier-1 escape (p, j, e)
    rk = np.empty(k)  # the robot's ranking of the K actions, where its pick is forbidden
    ranked = has_rank or kp < k
    safe2 = (radius + margin) ** 2
    for i in range(n):
        m = _elements(scan[i], cos, sin, range_max, reach, link, shadow, ox, oy, dx, dy)
        need = margin + hold if plan[i, 4] != 0 else margin  # held: leaving needs the extra
        any_ok = False
        for a in range(k):  # tier 1: safe for ever
            c, ep, ej, ee = _berth(a, first, pre, pre_j, pre_n, cen, ring_r, can_stay, radius,
                                   ox, oy, dx, dy, m, need, need)  # fmt: skip
            berth[i, a] = c
            esc[a, 0], esc[a, 1], esc[a, 2] = ep, ej, ee
            allowed[i, a] = c > need
            any_ok = any_ok or c > need
        tier[i] = 1
        pa, pp, pj, pe = plan[i, 0], plan[i, 1], plan[i, 2], plan[i, 3]
        plan[i, 0] = -1
        if not any_ok and pa >= 0:  # tier 2: the last tier-1 escape, while it stays > keep clear
            tier[i] = 2
            c = _plan_berth(pa, pp, pj, pe, first, pre, pre_j, pre_n, cen, ring_r, radius,
                            ox, oy, dx, dy, m)  # fmt: skip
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
                ok = _turn_ttc(a, first, t1, cont, t2, never, safe2, ox, oy, dx, dy, m) == never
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
                    a, first, t1, cont, t2, can_stay, never, radius, near_s, ox, oy, dx, dy, m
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
        if kp < k:
            recovery_row(rank[i], has_rank, p, kp, vw, turn, spin, stop, held[i], rk)
        elif has_rank:
            rk[:] = rank[i]
        pick = -1
        for a in range(k):
            if score[a] < s_best - tl:
                continue
            if pick < 0:
                pick = a
                continue
            da = _d2(vw, a, p)
            dp = _d2(vw, pick, p)
            if nearest and abs(da - dp) > 1e-12:  # the least change to the pick first
                if da < dp:
                    pick = a
            elif ranked:
                if rk[a] > rk[pick] or (np.isnan(rk[pick]) and not np.isnan(rk[a])):
                    pick = a
            elif da < dp:
                pick = a
        action[i] = pick
        if tier[i] == 1 and not can_stay:
            _shift(plan, i, pick, esc[pick, 0], esc[pick, 1], esc[pick, 2], esc_act)
    last = first.shape[1] - 1
    for i in range(n):  # the hold: set in tier 0, kept while the robot stays where it is
        a = action[i]
        stays = first[a, last, 0] == 0.0 and first[a, last, 1] == 0.0
        on = can_stay and hold > 0.0 and stays and (tier[i] == 0 or plan[i, 4] != 0)
        plan[i, 4] = 1 if on else 0
    if kp < k:  # the actions ran: each robot's held recovery turn
        for i in range(n):
            held[i] = recovery_held(action[i], kp, spin, held[i])
