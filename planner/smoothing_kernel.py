"""numba kernel of RibbonDP: a dynamic programme over portal crossings (ribbon-and-primitives.md 1.3).

Everything here is arithmetic over flat arrays prepared by planner.smoothing; validation, the
corridor and the result values live there.

State: a crossing of portal j (the exit of cell j) with its position, continuous heading, cost
(bending energy sum k^2 L) and parent. From a state at the entry of cell j the exact interval of
curvatures whose arc stays inside the (convex) cell and leaves through its exit portal is computed
in closed form from the funnel identity k_c(Q) = 2h/d^2 (a point Q is left of the arc of
curvature k from pose (p, theta) iff k < k_c(Q)); M curvatures are sampled from it (its ends and
k = 0 when admissible) and each arc is intersected analytically with the exit portal. States on a
portal are binned by (position along the portal, heading relative to the portal normal); each bin
keeps its cheapest and its most central state (never prune by cost alone).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Kernel status codes.
OK = 0
DEAD_END = 1  # no state reached the portal given by the failure index
NO_GOAL_STATE = 2  # the last portal was reached, but no state satisfies the goal heading


@njit(cache=True, inline="always")
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def _kc_extreme(px, py, ux, uy, ax, ay, bx, by, want_min):
    """min (want_min) or max of k_c(Q) = 2h/d^2 over the segment Q in [a, b] for the pose (p, u).

    h and d^2 are linear and quadratic in the segment parameter t, so the stationary points are
    the roots of a quadratic: a*h1*t^2 + 2*a*h0*t + (h0*b - h1*c) = 0.
    """
    dax = ax - px
    day = ay - py
    ex = bx - ax
    ey = by - ay
    h0 = -uy * dax + ux * day
    h1 = -uy * ex + ux * ey
    c = dax * dax + day * day
    b = 2.0 * (dax * ex + day * ey)
    a = ex * ex + ey * ey
    tiny = 1e-24
    d2_1 = a + b + c
    if c <= tiny or d2_1 <= tiny:
        # the boundary passes through the pose: no arc is admissible
        return -math.inf if want_min else math.inf
    v0 = 2.0 * h0 / c
    v1 = 2.0 * (h0 + h1) / d2_1
    best = min(v0, v1) if want_min else max(v0, v1)
    qa = a * h1
    qb = 2.0 * a * h0
    qc = h0 * b - h1 * c
    if abs(qa) > 1e-30:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = math.sqrt(disc)
            for sgn in (-1.0, 1.0):
                t = (-qb + sgn * sq) / (2.0 * qa)
                if 0.0 < t < 1.0:
                    d2 = a * t * t + b * t + c
                    if d2 > tiny:
                        v = 2.0 * (h0 + h1 * t) / d2
                        best = min(best, v) if want_min else max(best, v)
    elif abs(qb) > 1e-30:
        t = -qc / qb
        if 0.0 < t < 1.0:
            d2 = a * t * t + b * t + c
            if d2 > tiny:
                v = 2.0 * (h0 + h1 * t) / d2
                best = min(best, v) if want_min else max(best, v)
    return best


@njit(cache=True, inline="always")
def _arc_sc(k, s):
    """Stable (sin(ks)/k, (1 - cos(ks))/k) of an arc; (s, 0) for a straight."""
    if k == 0.0:
        return s, 0.0
    half = 0.5 * k * s
    sh = math.sin(half)
    return math.sin(k * s) / k, 2.0 * sh * sh / k


@njit(cache=True)
def _cross_line(px, py, ux, uy, k, rx, ry, mx, my, s_max):
    """Arc length s > 0 at which the arc from (p, u) with curvature k first crosses the line
    {X : (X - r) . m = 0} going forward (m points out of the cell); -1 when it does not within s_max."""
    nx = -uy
    ny = ux
    g0 = (px - rx) * mx + (py - ry) * my  # < 0 inside
    a = ux * mx + uy * my
    b = nx * mx + ny * my
    # initial guess
    s = -1.0
    if abs(k) < 1e-9:
        if a > 1e-15:
            s = -g0 / a
    else:
        # a sin(x) + b (1 - cos x) = -g0 k with x = k s  ->  sin(x - gam) = -g0 k - b
        gam = math.atan2(b, a)
        w = -g0 * k - b
        if abs(w) > 1.0:
            return -1.0
        base = math.asin(w)
        best = math.inf
        for x0 in (gam + base, gam + math.pi - base):
            # smallest positive turn in the direction of k
            if k > 0.0:
                x = x0 % (2.0 * math.pi)
            else:
                x = -((-x0) % (2.0 * math.pi))
            sc = x / k
            if sc > 1e-12 and sc < best:
                best = sc
        if best < math.inf:
            s = best
    if s <= 0.0 or s > s_max:
        return -1.0
    # polish with Newton on g(s) = g0 + a S(s) + b C(s)
    for _ in range(3):
        S, C = _arc_sc(k, s)
        g = g0 + a * S + b * C
        dg = a * math.cos(k * s) + b * math.sin(k * s)
        if abs(dg) < 1e-14:
            break
        s -= g / dg
    if s <= 0.0 or s > s_max:
        return -1.0
    return s


@njit(cache=True)
def _ray_exit(poly, px, py, ux, uy):
    """Distance along the ray (p, u) to the boundary of a convex counter-clockwise polygon."""
    n = poly.shape[0]
    best = math.inf
    for i in range(n):
        ax = poly[i, 0]
        ay = poly[i, 1]
        j = (i + 1) % n
        nx = poly[j, 1] - ay  # outward normal of edge i -> j
        ny = -(poly[j, 0] - ax)
        den = nx * ux + ny * uy
        num = (ax - px) * nx + (ay - py) * ny
        if num < -1e-12 * (nx * nx + ny * ny):
            return 0.0  # p is outside this edge (beyond rounding)
        if den > 1e-15:
            best = min(best, max(num, 0.0) / den)
    return best


@njit(cache=True)
def ribbon_dp(
    lsegs,
    nl,
    rsegs,
    nr,
    portals,
    normals,
    p0x,
    p0y,
    th0,
    kmax,
    n_samples,
    n_pos,
    n_head,
    goal_yaw,
    goal_tol,
    use_goal_yaw,
    goal_poly,
    min_extension,
):
    """Run the DP over C cells with exits.

    lsegs, rsegs (C, S, 4) chain segments (ax, ay, bx, by); nl, nr (C,) counts; portals (C, 4)
    exit portal (right x, y, left x, y); normals (C,) yaw of each portal's outward normal;
    start pose (p0x, p0y, th0); kmax = 1/r_min; n_samples curvatures per state; n_pos x n_head
    bins per portal; a final state must have its heading within goal_tol of goal_yaw (when
    use_goal_yaw) and room for a straight of min_extension inside goal_poly (M, 2), the
    counter-clockwise goal cell. Returns (status, fail_index, arcs (C, 5) x0, y0, yaw0, kappa, length,
    cost, end pose (3,) on the last portal).
    """
    C = lsegs.shape[0]
    cap = n_pos * n_head * 2
    total = C * cap
    sx = np.empty(total)
    sy = np.empty(total)
    sth = np.empty(total)
    scost = np.empty(total)
    sk = np.empty(total)
    slen = np.empty(total)
    scent = np.empty(total)
    spar = np.empty(total, np.int64)
    sid = np.full(total, -1, np.int64)
    arcs = np.zeros((C, 5))
    end = np.zeros(3)
    cand = 0
    span_max = 0.0
    for j in range(C):
        ex = portals[j, 2] - portals[j, 0]
        ey = portals[j, 3] - portals[j, 1]
        span_max = max(span_max, math.sqrt(ex * ex + ey * ey))
    s_max = 20.0 * span_max + 1.0
    ks = np.empty(n_samples + 1)
    for j in range(C):
        rx = portals[j, 0]
        ry = portals[j, 1]
        lx = portals[j, 2]
        ly = portals[j, 3]
        vx = lx - rx
        vy = ly - ry
        plen2 = vx * vx + vy * vy
        mx = math.cos(normals[j])
        my = math.sin(normals[j])
        base_out = j * cap
        n_prev = 1 if j == 0 else cap
        base_in = (j - 1) * cap
        written = 0
        for si in range(n_prev):
            if j == 0:
                px = p0x
                py = p0y
                th = th0
                cost = 0.0
                parent = -1
            else:
                g = base_in + si
                if sid[g] < 0:
                    continue
                if si % 2 == 1 and sid[g] == sid[g - 1]:
                    continue  # the bin's cheapest is also its most central
                px = sx[g]
                py = sy[g]
                th = sth[g]
                cost = scost[g]
                parent = g
            ux = math.cos(th)
            uy = math.sin(th)
            hi = kmax
            lo = -kmax
            for q in range(nl[j]):
                v = _kc_extreme(px, py, ux, uy, lsegs[j, q, 0], lsegs[j, q, 1], lsegs[j, q, 2], lsegs[j, q, 3], True)
                if v < hi:
                    hi = v
            if lo > hi:
                continue
            for q in range(nr[j]):
                v = _kc_extreme(px, py, ux, uy, rsegs[j, q, 0], rsegs[j, q, 1], rsegs[j, q, 2], rsegs[j, q, 3], False)
                if v > lo:
                    lo = v
            if lo > hi:
                continue
            m = 0
            if hi - lo < 1e-12 or n_samples == 1:
                ks[0] = 0.5 * (lo + hi)
                m = 1
            else:
                for i in range(n_samples):
                    ks[i] = lo + (hi - lo) * i / (n_samples - 1)
                m = n_samples
                if lo < 0.0 < hi:
                    ks[m] = 0.0
                    m += 1
            for i in range(m):
                k = ks[i]
                s = _cross_line(px, py, ux, uy, k, rx, ry, mx, my, s_max)
                if s < 0.0:
                    continue
                S, Cc = _arc_sc(k, s)
                qx = px + ux * S - uy * Cc
                qy = py + uy * S + ux * Cc
                # position along the portal: 0 at the right end, 1 at the left end
                u = ((qx - rx) * vx + (qy - ry) * vy) / plen2
                if u < -1e-9 or u > 1.0 + 1e-9:
                    continue
                u = min(max(u, 0.0), 1.0)
                th2 = th + k * s
                rel = _wrap(th2 - normals[j])
                if abs(rel) >= 0.5 * math.pi:
                    continue
                c2 = cost + k * k * s
                pb = min(int(u * n_pos), n_pos - 1)
                hb = min(int((rel + 0.5 * math.pi) / math.pi * n_head), n_head - 1)
                slot = base_out + (pb * n_head + hb) * 2
                cent = abs(u - 0.5)
                this_id = cand
                cand += 1
                for t in range(2):
                    gs = slot + t
                    if t == 0:
                        better = sid[gs] < 0 or c2 < scost[gs]
                    else:
                        better = sid[gs] < 0 or cent < scent[gs]
                    if better:
                        sx[gs] = qx
                        sy[gs] = qy
                        sth[gs] = th2
                        scost[gs] = c2
                        sk[gs] = k
                        slen[gs] = s
                        scent[gs] = cent
                        spar[gs] = parent
                        sid[gs] = this_id
                        written += 1
        if written == 0:
            return DEAD_END, j, arcs, 0.0, end
    # best final state
    best = -1
    best_cost = math.inf
    base = (C - 1) * cap
    for si in range(cap):
        g = base + si
        if sid[g] < 0:
            continue
        if use_goal_yaw and abs(_wrap(sth[g] - goal_yaw)) > goal_tol:
            continue
        if _ray_exit(goal_poly, sx[g], sy[g], math.cos(sth[g]), math.sin(sth[g])) < min_extension:
            continue
        if scost[g] < best_cost:
            best_cost = scost[g]
            best = g
    if best < 0:
        return NO_GOAL_STATE, C - 1, arcs, 0.0, end
    end[0] = sx[best]
    end[1] = sy[best]
    end[2] = sth[best]
    g = best
    for j in range(C - 1, -1, -1):
        par = spar[g]
        if par < 0:
            arcs[j, 0] = p0x
            arcs[j, 1] = p0y
            arcs[j, 2] = th0
        else:
            arcs[j, 0] = sx[par]
            arcs[j, 1] = sy[par]
            arcs[j, 2] = sth[par]
        arcs[j, 3] = sk[g]
        arcs[j, 4] = slen[g]
        g = par
    return OK, -1, arcs, best_cost, end
