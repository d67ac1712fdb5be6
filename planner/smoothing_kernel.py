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

#: Crossings closer than this fraction of the portal to its ends are discarded.
PORTAL_END_GUARD = 1e-5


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


@njit(cache=True, inline="always")
def _cross_line(px, py, ux, uy, k, rx, ry, mx, my, s_max):
    """Arc length s > 0 at which the arc from (p, u) with curvature k first crosses the line
    {X : (X - r) . m = 0} going forward (m points out of the cell); -1 when it does not within s_max.

    Closed form sin(k s - gam) = w for curvatures that are not tiny; for nearly straight arcs the
    straight-line solution polished by Newton steps (the closed form loses accuracy as 1/k).
    """
    nx = -uy
    ny = ux
    g0 = (px - rx) * mx + (py - ry) * my  # < 0 inside
    a = ux * mx + uy * my
    b = nx * mx + ny * my
    if abs(k) < 1e-6:
        if a <= 1e-15:
            return -1.0
        s = -g0 / a
        for _ in range(2):
            S, C = _arc_sc(k, s)
            g = g0 + a * S + b * C
            dg = a * math.cos(k * s) + b * math.sin(k * s)
            if abs(dg) < 1e-14:
                break
            s -= g / dg
    else:
        # a sin(x) + b (1 - cos x) = -g0 k with x = k s  ->  sin(x - gam) = -g0 k - b
        gam = math.atan2(b, a)
        w = -g0 * k - b
        if abs(w) > 1.0:
            return -1.0
        base = math.asin(w)
        s = math.inf
        two_pi = 2.0 * math.pi
        for x0 in (gam + base, gam + math.pi - base):
            # smallest positive turn in the direction of k
            x = x0 % two_pi if k > 0.0 else -((-x0) % two_pi)
            sc = x / k
            if 1e-12 < sc < s:
                s = sc
    if not (0.0 < s <= s_max):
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


@njit(cache=True, inline="always")
def _interval(j, px, py, ux, uy, lsegs, nl, rsegs, nr, kmax):
    """Exact curvature interval [lo, hi] of arcs from (p, u) that stay inside cell j (lo > hi: none)."""
    hi = kmax
    lo = -kmax
    for q in range(nl[j]):
        v = _kc_extreme(px, py, ux, uy, lsegs[j, q, 0], lsegs[j, q, 1], lsegs[j, q, 2], lsegs[j, q, 3], True)
        if v < hi:
            hi = v
    if lo > hi:
        return lo, hi
    for q in range(nr[j]):
        v = _kc_extreme(px, py, ux, uy, rsegs[j, q, 0], rsegs[j, q, 1], rsegs[j, q, 2], rsegs[j, q, 3], False)
        if v > lo:
            lo = v
    return lo, hi


@njit(cache=True, inline="always")
def _sample(lo, hi, n_samples, ks):
    """Curvatures to try from [lo, hi]: n_samples evenly with both ends, plus 0 when inside; count."""
    if hi - lo < 1e-12 or n_samples == 1:
        ks[0] = 0.5 * (lo + hi)
        return 1
    for i in range(n_samples):
        ks[i] = lo + (hi - lo) * i / (n_samples - 1)
    if lo < 0.0 < hi:
        ks[n_samples] = 0.0
        return n_samples + 1
    return n_samples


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
    n_central,
    split,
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
    bins per portal keep their cheapest state, and n_pos x n_central coarser bins (0: none) their
    most central one (closest to the portal's middle); ``split`` also tries two arcs in a cell
    (an S-bend: the first arc to half its crossing length, then a second one from there). A
    final state must have its heading within goal_tol of goal_yaw (when use_goal_yaw) and room
    for a straight of min_extension inside goal_poly (M, 2), the counter-clockwise goal cell.
    Returns (status, fail_index, arcs (2C, 5) x0, y0, yaw0, kappa, length (two per cell, the
    second of zero length when unused), cost, end pose (3,) on the last portal).
    """
    C = lsegs.shape[0]
    n_fine = n_pos * n_head
    cap = n_fine + n_pos * n_central
    total = C * cap
    st = np.empty((total, 9))  # x, y, yaw, cost, k, len, k1, len1, centrality
    spar = np.empty(total, np.int64)
    sfine = np.empty(total, np.int64)
    sid = np.full(total, -1, np.int64)
    arcs = np.zeros((2 * C, 5))
    end = np.zeros(3)
    cand = 0
    span_max = 0.0
    for j in range(C):
        ex = portals[j, 2] - portals[j, 0]
        ey = portals[j, 3] - portals[j, 1]
        span_max = max(span_max, math.sqrt(ex * ex + ey * ey))
    s_max = 20.0 * span_max + 1.0
    ks = np.empty(n_samples + 1)
    ks2 = np.empty(n_samples + 1)
    cand_row = np.empty(9)
    for j in range(C):
        rx = portals[j, 0]
        ry = portals[j, 1]
        vx = portals[j, 2] - rx
        vy = portals[j, 3] - ry
        plen2 = vx * vx + vy * vy
        mx = math.cos(normals[j])
        my = math.sin(normals[j])
        # the line the cell is entered through, with its normal pointing back out
        if j == 0:
            ex0, ey0, emx, emy = p0x, p0y, -math.cos(th0), -math.sin(th0)
        else:
            ex0, ey0 = portals[j - 1, 0], portals[j - 1, 1]
            emx, emy = -math.cos(normals[j - 1]), -math.sin(normals[j - 1])
        base_out = j * cap
        n_prev = 1 if j == 0 else cap
        base_in = (j - 1) * cap
        written = 0
        for si in range(n_prev):
            if j == 0:
                px, py, th, cost, parent = p0x, p0y, th0, 0.0, -1
            else:
                g = base_in + si
                if sid[g] < 0:
                    continue
                if si >= n_fine and sid[g] == sid[base_in + sfine[g]]:
                    continue  # this most central state is also the cheapest of its bin
                px, py, th, cost, parent = st[g, 0], st[g, 1], st[g, 2], st[g, 3], g
            ux = math.cos(th)
            uy = math.sin(th)
            lo, hi = _interval(j, px, py, ux, uy, lsegs, nl, rsegs, nr, kmax)
            if lo > hi:
                continue
            m = _sample(lo, hi, n_samples, ks)
            for i in range(m):
                k = ks[i]
                s = _cross_line(px, py, ux, uy, k, rx, ry, mx, my, s_max)
                if s < 0.0:
                    continue
                for piece in range(2 if split else 1):
                    if piece == 0:
                        # one arc through the cell
                        qx0, qy0, th1, k1, s1, c1 = px, py, th, 0.0, 0.0, cost
                        k2, s2 = k, s
                        m2 = 1
                    else:
                        # S-bend: this arc to half way, then a second arc from there
                        s1 = 0.5 * s
                        k1 = k
                        S1, C1 = _arc_sc(k1, s1)
                        qx0 = px + ux * S1 - uy * C1
                        qy0 = py + uy * S1 + ux * C1
                        th1 = th + k1 * s1
                        c1 = cost + k1 * k1 * s1
                        lo2, hi2 = _interval(j, qx0, qy0, math.cos(th1), math.sin(th1), lsegs, nl, rsegs, nr, kmax)
                        if lo2 > hi2:
                            break
                        m2 = _sample(lo2, hi2, n_samples, ks2)
                    u1x = math.cos(th1)
                    u1y = math.sin(th1)
                    for i2 in range(m2):
                        if piece == 1:
                            k2 = ks2[i2]
                            if abs(k2 - k1) < 1e-12:
                                continue  # the single arc, already offered
                            s2 = _cross_line(qx0, qy0, u1x, u1y, k2, rx, ry, mx, my, s_max)
                            if s2 < 0.0:
                                continue
                            sb = _cross_line(qx0, qy0, u1x, u1y, k2, ex0, ey0, emx, emy, s_max)
                            if 0.0 < sb < s2:
                                continue  # it would leave back through the entry first
                        S, Cc = _arc_sc(k2, s2)
                        qx = qx0 + u1x * S - u1y * Cc
                        qy = qy0 + u1y * S + u1x * Cc
                        # position along the portal: 0 at the right end, 1 at the left end
                        u = ((qx - rx) * vx + (qy - ry) * vy) / plen2
                        # crossings at a portal's very ends would start the next arc on a corner
                        # of the next cell, where the funnel test is ill-conditioned
                        if u < PORTAL_END_GUARD or u > 1.0 - PORTAL_END_GUARD:
                            continue
                        th2 = th1 + k2 * s2
                        rel = _wrap(th2 - normals[j])
                        if abs(rel) >= 0.5 * math.pi:
                            continue
                        pb = min(int(u * n_pos), n_pos - 1)
                        hb = min(int((rel + 0.5 * math.pi) / math.pi * n_head), n_head - 1)
                        fine = pb * n_head + hb
                        cand_row[0] = qx
                        cand_row[1] = qy
                        cand_row[2] = th2
                        cand_row[3] = c1 + k2 * k2 * s2
                        cand_row[4] = k2
                        cand_row[5] = s2
                        cand_row[6] = k1
                        cand_row[7] = s1
                        cand_row[8] = abs(u - 0.5)
                        this_id = cand
                        cand += 1
                        for t in range(2 if n_central > 0 else 1):
                            if t == 0:
                                gs = base_out + fine
                                better = sid[gs] < 0 or cand_row[3] < st[gs, 3]
                            else:
                                gs = base_out + n_fine + pb * n_central + (hb * n_central) // n_head
                                better = sid[gs] < 0 or cand_row[8] < st[gs, 8]
                            if better:
                                st[gs, :] = cand_row
                                sfine[gs] = fine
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
        if use_goal_yaw and abs(_wrap(st[g, 2] - goal_yaw)) > goal_tol:
            continue
        if _ray_exit(goal_poly, st[g, 0], st[g, 1], math.cos(st[g, 2]), math.sin(st[g, 2])) < min_extension:
            continue
        if st[g, 3] < best_cost:
            best_cost = st[g, 3]
            best = g
    if best < 0:
        return NO_GOAL_STATE, C - 1, arcs, 0.0, end
    end[0] = st[best, 0]
    end[1] = st[best, 1]
    end[2] = st[best, 2]
    g = best
    for j in range(C - 1, -1, -1):
        par = spar[g]
        if par < 0:
            x, y, th = p0x, p0y, th0
        else:
            x, y, th = st[par, 0], st[par, 1], st[par, 2]
        k1, s1 = st[g, 6], st[g, 7]
        if s1 > 0.0:
            # the S-bend's first arc, and the pose where the second begins (same arithmetic as above)
            arcs[2 * j, 0] = x
            arcs[2 * j, 1] = y
            arcs[2 * j, 2] = th
            arcs[2 * j, 3] = k1
            arcs[2 * j, 4] = s1
            S1, C1 = _arc_sc(k1, s1)
            ux = math.cos(th)
            uy = math.sin(th)
            x, y, th = x + ux * S1 - uy * C1, y + uy * S1 + ux * C1, th + k1 * s1
        arcs[2 * j + 1, 0] = x
        arcs[2 * j + 1, 1] = y
        arcs[2 * j + 1, 2] = th
        arcs[2 * j + 1, 3] = st[g, 4]
        arcs[2 * j + 1, 4] = st[g, 5]
        g = par
    return OK, -1, arcs, best_cost, end
