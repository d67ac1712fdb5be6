"""Feasibility certificate of a smooth path, computed independently of the smoother.

Nothing here reuses the smoother's construction (planner.smoothing, planner.ribbon, the kernel):
the corridor is rebuilt as the boundary of the union of the path's cells (edges with no path cell
on the other side), arcs are evaluated with a different closed form (chord length
``t * sinc(k t / 2)``), and the margin to the corridor is the exact minimum distance between each
arc and each boundary segment (design.md section 5).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from hexgrid import DIRECTIONS, Layout, as_cells

from .results import Certificate, Pose, SmoothPath

#: Largest heading jump (rad) allowed at a joint between pieces (G1).
HEADING_TOL = 1e-9
#: Largest start yaw error (rad).
START_YAW_TOL = 1e-9
#: Default goal yaw tolerance (rad), the same default as the smoother's.
DEFAULT_GOAL_YAW_TOLERANCE = math.radians(10.0)
#: Dense resampling step as a fraction of r_c.
DENSE_FRACTION = 0.02
#: Relative slack on the curvature bound (rounding of 1/r_min).
KAPPA_REL_TOL = 1e-9


class ObstacleDistance(Protocol):
    """Anything with ``distance(xy (M, 2)) -> (M,)``: metres to the nearest raw obstacle."""

    def distance(self, xy: np.ndarray) -> np.ndarray: ...


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def arc_points(arcs: np.ndarray, piece: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 2) and headings (M,) at arc length t along pieces ``piece`` of ``arcs`` (K, 5).

    Chord form: the chord of length t * sinc(k t / 2) leaves the start at heading yaw0 + k t / 2.
    """
    x0, y0, th0, k = arcs[piece, 0], arcs[piece, 1], arcs[piece, 2], arcs[piece, 3]
    half = 0.5 * k * t
    chord = t * np.sinc(half / np.pi)
    ang = th0 + half
    return np.stack([x0 + chord * np.cos(ang), y0 + chord * np.sin(ang)], axis=1), th0 + k * t


def dense_samples(arcs: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 2) every <= spacing along the arcs (ends of every piece included) and their piece."""
    L = arcs[:, 4]
    n = np.maximum(np.ceil(L / spacing).astype(np.int64), 1) + 1
    piece = np.repeat(np.arange(len(arcs)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    frac = (np.arange(len(piece)) - first) / (n[piece] - 1)
    pts, _ = arc_points(arcs, piece, frac * L[piece])
    return pts, piece


def corridor_boundary(layout: Layout, cells: np.ndarray) -> np.ndarray:
    """Boundary segments (S, 2, 2) of the union of the cells: edges with no listed cell beyond."""
    c = np.unique(as_cells(cells), axis=0)
    nb = c[:, None, :] + DIRECTIONS[None, :, :]  # (N, 6, 2) neighbour across edge d
    open_edge = ~np.isin(_cell_key(nb.reshape(-1, 2)), _cell_key(c)).reshape(-1, 6)
    corners = layout.corners(c)
    d = np.arange(6)
    segs = np.stack([corners[:, (d - 1) % 6], corners[:, d]], axis=2)  # (N, 6, 2, 2)
    return segs[open_edge].reshape(-1, 2, 2)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.where(den > 0, np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _segments_intersect(p1, p2, q1, q2) -> np.ndarray:
    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0)


def _on_arc(phi: np.ndarray, phi0: np.ndarray, sweep: np.ndarray) -> np.ndarray:
    """Is the polar angle phi on the arc that starts at angle phi0 and sweeps ``sweep`` (signed)?"""
    rel = np.where(sweep >= 0, (phi - phi0) % (2 * np.pi), (phi0 - phi) % (2 * np.pi))
    return rel <= np.abs(sweep) + 1e-15


def arc_segment_distance(arcs: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact minimum distance between each arc (P, 5) and segment (a, b) (P, 2), 0 when they meet.

    Candidates: intersections (distance 0), the ends of either against the other, and the two
    arc points whose radius is perpendicular to the segment's line (when both feet are interior).
    Nearly straight pieces (|k| L < 3e-8) are treated as segments with their sagitta subtracted.
    """
    x0, y0, th0, k, L = arcs.T
    p0 = np.stack([x0, y0], axis=1)
    p1, _ = arc_points(arcs, np.arange(len(arcs)), L)
    out = np.minimum.reduce(
        [
            _point_segment_distance(p0, a, b),
            _point_segment_distance(p1, a, b),
        ]
    )
    straight = np.abs(k) * L < 3e-8
    # straight pieces: segment-segment
    if np.any(straight):
        s = straight
        d = np.minimum(_point_segment_distance(a[s], p0[s], p1[s]), _point_segment_distance(b[s], p0[s], p1[s]))
        d = np.minimum(d, out[s])
        d = np.where(_segments_intersect(p0[s], p1[s], a[s], b[s]), 0.0, d)
        out[s] = np.maximum(d - np.abs(k[s]) * L[s] ** 2 / 8.0, 0.0)
    cv = ~straight
    if np.any(cv):
        kk, pp0, aa, bb = k[cv], p0[cv], a[cv], b[cv]
        rho = 1.0 / np.abs(kk)
        nrm = np.stack([-np.sin(th0[cv]), np.cos(th0[cv])], axis=1)
        cen = pp0 + nrm / kk[:, None]
        phi0 = np.arctan2(pp0[:, 1] - cen[:, 1], pp0[:, 0] - cen[:, 0])
        sweep = kk * L[cv]

        def point_arc(p):
            v = p - cen
            dist_c = np.linalg.norm(v, axis=1)
            phi = np.arctan2(v[:, 1], v[:, 0])
            on = _on_arc(phi, phi0, sweep)
            return np.where(on, np.abs(dist_c - rho), np.inf)

        best = np.minimum(out[cv], np.minimum(point_arc(aa), point_arc(bb)))
        ab = bb - aa
        ln = np.linalg.norm(ab, axis=1)
        ln_safe = np.where(ln > 0, ln, 1.0)
        tdir = ab / ln_safe[:, None]
        ndir = np.stack([-tdir[:, 1], tdir[:, 0]], axis=1)
        h = np.einsum("ij,ij->i", cen - aa, ndir)  # signed distance of the centre from the line
        tf = np.einsum("ij,ij->i", cen - aa, tdir)  # foot of the centre along the segment
        foot_in = (ln > 0) & (tf >= 0) & (tf <= ln)
        # radial points perpendicular to the line
        for sgn in (1.0, -1.0):
            dirv = -np.sign(np.where(h == 0, 1.0, h))[:, None] * ndir * sgn
            q = cen + rho[:, None] * dirv
            phi = np.arctan2(dirv[:, 1], dirv[:, 0])
            on = _on_arc(phi, phi0, sweep) & foot_in
            dline = np.abs(np.einsum("ij,ij->i", q - aa, ndir))
            best = np.where(on, np.minimum(best, dline), best)
        # circle-line intersections on both the arc and the segment
        disc = rho**2 - h**2
        ok = (disc >= 0) & (ln > 0)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        for sgn in (1.0, -1.0):
            t = tf + sgn * sq
            q = aa + t[:, None] * tdir
            phi = np.arctan2(q[:, 1] - cen[:, 1], q[:, 0] - cen[:, 0])
            hit = ok & (t >= 0) & (t <= ln) & _on_arc(phi, phi0, sweep)
            best = np.where(hit, 0.0, best)
        out[cv] = best
    return out


def certify(
    path: SmoothPath,
    layout: Layout,
    cells: np.ndarray,
    r_min: float,
    *,
    start_pose: Pose | tuple,
    goal_yaw: float | None = None,
    goal_yaw_tolerance: float = DEFAULT_GOAL_YAW_TOLERANCE,
    obstacles: ObstacleDistance | None = None,
    footprint_radius: float | None = None,
) -> Certificate:
    """Check a smooth path against its grid path.

    ``path`` the smooth path; ``cells`` (N, 2) its grid path; ``r_min`` (m); ``start_pose`` a
    Pose or (x, y[, yaw]) — the yaw is checked when not None; ``goal_yaw`` (rad) checked within
    ``goal_yaw_tolerance``; ``obstacles`` anything with ``distance(xy (M, 2)) -> (M,)`` (m), then
    the minimum clearance over a dense resampling must be >= ``footprint_radius`` (0 if None).

    Returns a Certificate; ``ok`` only when every check holds, ``reasons`` lists the failures.
    """
    c = as_cells(cells)
    arcs = np.asarray(path.arcs, dtype=float).reshape(-1, 5)
    if isinstance(start_pose, Pose):
        sx, sy, syaw = start_pose.x, start_pose.y, start_pose.yaw
    else:
        sx, sy = float(start_pose[0]), float(start_pose[1])
        syaw = start_pose[2] if len(start_pose) > 2 else None
    kappa_limit = 1.0 / r_min
    reasons: list[str] = []
    if len(arcs) == 0 or not np.all(np.isfinite(arcs)) or np.any(arcs[:, 4] < 0):
        return Certificate(
            ok=False, max_abs_kappa=math.nan, kappa_limit=kappa_limit, min_margin_to_corridor=-math.inf,
            min_clearance=None, footprint_radius=footprint_radius, max_heading_jump=math.nan,
            start_position_error=math.nan, start_yaw_error=None, end_in_goal_cell=False,
            goal_yaw_error=None, length=0.0, reasons=("the path has no valid pieces",),
        )
    scale = max(1.0, float(np.abs(arcs[:, :2]).max()))
    spacing = DENSE_FRACTION * layout.r_c
    pts, piece = dense_samples(arcs, spacing)

    # curvature: every piece and every reported sample
    max_k = float(np.abs(arcs[:, 3]).max())
    if len(path.kappa):
        max_k = max(max_k, float(np.abs(path.kappa).max()))
    if max_k > kappa_limit * (1.0 + KAPPA_REL_TOL):
        reasons.append(f"max |kappa| {max_k:.6g} exceeds 1/r_min = {kappa_limit:.6g}")

    # the reported samples must lie on the arc list
    if len(path.s):
        cum = np.concatenate([[0.0], np.cumsum(arcs[:, 4])])
        pc = np.clip(np.searchsorted(cum, path.s, side="right") - 1, 0, len(arcs) - 1)
        sp, syw = arc_points(arcs, pc, np.asarray(path.s) - cum[pc])
        dev = max(
            float(np.max(np.hypot(sp[:, 0] - path.x, sp[:, 1] - path.y))),
            float(np.max(np.abs(_wrap(syw - np.asarray(path.yaw))))) * layout.r_c,
        )
        if dev > 1e-6 * layout.r_c:
            reasons.append(f"the samples deviate from the arc list by {dev:.3g}")

    # joints (G1, and no gaps)
    ends, end_yaw = arc_points(arcs, np.arange(len(arcs)), arcs[:, 4])
    jump = np.abs(_wrap(end_yaw[:-1] - arcs[1:, 2])) if len(arcs) > 1 else np.zeros(0)
    max_jump = float(jump.max()) if len(jump) else 0.0
    if max_jump > HEADING_TOL:
        reasons.append(f"heading jumps by {max_jump:.3g} rad at a joint")
    if len(arcs) > 1:
        gap = float(np.max(np.hypot(*(ends[:-1] - arcs[1:, :2]).T)))
        if gap > 1e-9 * scale:
            reasons.append(f"position gap of {gap:.3g} m at a joint")

    # start pose
    start_err = float(math.hypot(arcs[0, 0] - sx, arcs[0, 1] - sy))
    if start_err > 1e-9 * scale:
        reasons.append(f"path starts {start_err:.3g} m from the start pose")
    start_yaw_err = None
    if syaw is not None:
        start_yaw_err = float(abs(_wrap(arcs[0, 2] - float(syaw))))
        if start_yaw_err > START_YAW_TOL:
            reasons.append(f"start yaw is off by {start_yaw_err:.3g} rad")

    # corridor: inside the union of the cells, exact distance to its boundary
    inside = np.isin(_cell_key(layout.world_to_cell(pts)), _cell_key(c))
    bnd = corridor_boundary(layout, c)
    margin = _min_boundary_distance(arcs, bnd, 2.0 * layout.r_c)
    if not inside.all():
        far = _points_to_segments(pts[~inside], bnd)
        margin = -float(far.max())
        reasons.append("the path leaves the union of its cells")
    elif margin <= 0.0:
        reasons.append("the path touches the corridor boundary")

    # end in the goal cell, goal yaw
    end_cell = layout.world_to_cell(ends[-1:])[0]
    goal_poly = layout.corners(c[-1:])[0]
    in_goal = bool(np.array_equal(end_cell, c[-1])) and _strictly_inside(goal_poly, ends[-1])
    if not in_goal:
        reasons.append("the path does not end inside the goal cell")
    goal_err = None
    if goal_yaw is not None:
        goal_err = float(abs(_wrap(end_yaw[-1] - goal_yaw)))
        if goal_err > goal_yaw_tolerance:
            reasons.append(f"goal yaw is off by {goal_err:.3g} rad (tolerance {goal_yaw_tolerance:.3g})")

    clearance = None
    if obstacles is not None:
        clearance = float(np.min(np.asarray(obstacles.distance(pts), dtype=float)))
        need = 0.0 if footprint_radius is None else float(footprint_radius)
        if not clearance >= need:
            reasons.append(f"clearance {clearance:.3g} m is below the footprint radius {need:.3g} m")

    return Certificate(
        ok=not reasons,
        max_abs_kappa=max_k,
        kappa_limit=kappa_limit,
        min_margin_to_corridor=float(margin),
        min_clearance=clearance,
        footprint_radius=footprint_radius,
        max_heading_jump=max_jump,
        start_position_error=start_err,
        start_yaw_error=start_yaw_err,
        end_in_goal_cell=in_goal,
        goal_yaw_error=goal_err,
        length=float(arcs[:, 4].sum()),
        reasons=tuple(reasons),
    )


def _cell_key(cells: np.ndarray) -> np.ndarray:
    return cells[:, 0].astype(np.int64) * (1 << 32) + cells[:, 1].astype(np.int64)


def _strictly_inside(poly: np.ndarray, p: np.ndarray) -> bool:
    e = np.roll(poly, -1, axis=0) - poly
    w = p[None, :] - poly
    return bool(np.all(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] > 0.0))


def _points_to_segments(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance of each point (M, 2) to the nearest segment (S, 2, 2)."""
    m, s = len(p), len(segs)
    pi = np.repeat(p, s, axis=0)
    a = np.tile(segs[:, 0], (m, 1))
    b = np.tile(segs[:, 1], (m, 1))
    return _point_segment_distance(pi, a, b).reshape(m, s).min(axis=1)


def _min_boundary_distance(arcs: np.ndarray, segs: np.ndarray, reach: float) -> float:
    """Exact min distance between the arcs and the boundary segments, over the (arc, segment)
    pairs that come within ``reach`` of each other; ``reach`` when no pair is that close."""
    if len(segs) == 0:
        return reach
    spacing = 0.25 * reach
    pts, piece = dense_samples(arcs, spacing)
    mid = segs.mean(axis=1)
    half = 0.5 * np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    # any arc point within reach of a segment is within reach + half + spacing of a sample
    tree = cKDTree(pts)
    hits = tree.query_ball_point(mid, half + reach + spacing)
    js = np.repeat(np.arange(len(segs)), [len(h) for h in hits])
    if len(js) == 0:
        return reach
    ia = piece[np.concatenate(hits).astype(np.int64)]
    key = np.unique(ia * len(segs) + js)
    ia, js = np.divmod(key, len(segs))
    d = arc_segment_distance(arcs[ia], segs[js, 0], segs[js, 1])
    return float(min(d.min(), reach))
