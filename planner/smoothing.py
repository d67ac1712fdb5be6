"""The ribbon smoother: a G1 arc spline inside the cells of a grid path (design.md section 5).

RibbonDP (ribbon-and-primitives.md 1.3): one constant-curvature arc per cell (two for an S-bend
in the finer passes) with knots on the portals, found by a dynamic programme over portal
crossings (planner.smoothing_kernel) that minimises the bending energy sum(k^2 L) under |k| <= 1/r_min. The path starts exactly at the
start pose, crosses every portal inside its (margin-shrunk) span and, after the last portal,
continues straight into the goal cell, so it ends strictly inside the goal cell. When the
discretisation misses a solution, the DP is repeated with finer settings before it fails.

The result is checked independently by planner.certificate; this module makes no claim the
certificate does not verify.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexgrid import Layout, as_cells

from . import smoothing_kernel as _k
from .ribbon import MAX_CHAIN_SEGMENTS, Corridor, RibbonError, build_corridor
from .results import SmoothPath

#: Default tolerance (rad) on the final heading when a goal yaw is requested.
DEFAULT_GOAL_YAW_TOLERANCE = math.radians(10.0)
#: Default inward margin of the corridor, as a fraction of r_c (ribbon-and-primitives.md 1.3:
#: without a margin tight arcs graze the boundary at rounding level).
DEFAULT_MARGIN_FRACTION = 0.01


#: The final straight inside the goal cell must have room for at least this fraction of r_c.
MIN_EXTENSION_FRACTION = 0.2


@dataclass(frozen=True)
class DPSettings:
    """Discretisation of one RibbonDP pass: curvatures sampled per state, position x heading
    bins that keep their cheapest state, and position x ``n_central`` heading groups that keep
    their most central state (so that pruning is never by cost alone); ``split`` also tries two
    arcs per cell (S-bends)."""

    n_samples: int
    n_pos: int
    n_head: int
    n_central: int
    split: bool = False


#: Passes tried in order until one succeeds: fast first, then finer.
DEFAULT_PASSES = (
    DPSettings(n_samples=5, n_pos=4, n_head=24, n_central=4),
    DPSettings(n_samples=7, n_pos=8, n_head=48, n_central=8, split=True),
    DPSettings(n_samples=11, n_pos=12, n_head=72, n_central=72, split=True),
)


@dataclass(frozen=True)
class SmoothResult:
    """Outcome of :func:`smooth`.

    ``path`` is the smooth path when ``ok``; otherwise ``reason`` says why and
    ``failed_cell`` / ``failed_portal`` name where the smoother dead-ended (the furthest dead end
    of its DP passes; portal j joins cells j and j+1; ``failed_portal`` is None when the failure
    is not at a portal). ``bending_energy``
    is sum(k^2 L) (1/m), ``median_abs_kappa`` the length-weighted median of |k| (1/m) and
    ``max_abs_kappa`` its maximum; ``passes`` the number of DP passes run; ``end_extension``
    the length (m) of the final straight piece inside the goal cell (the last arc).
    """

    ok: bool
    path: SmoothPath | None
    reason: str = ""
    failed_cell: int | None = None
    failed_portal: int | None = None
    bending_energy: float = math.nan
    median_abs_kappa: float = math.nan
    max_abs_kappa: float = math.nan
    passes: int = 0
    end_extension: float = 0.0


def _failure(reason: str, cell: int | None, portal: int | None, passes: int = 0) -> SmoothResult:
    return SmoothResult(ok=False, path=None, reason=reason, failed_cell=cell, failed_portal=portal, passes=passes)


def _inside_convex(poly: np.ndarray, p: np.ndarray) -> bool:
    """True when p is strictly inside the counter-clockwise convex polygon (M, 2)."""
    e = np.roll(poly, -1, axis=0) - poly
    w = p[None, :] - poly
    return bool(np.all(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] > 0.0))


def _start_chains(corridor: Corridor, p0: np.ndarray, th0: float):
    """Chains of the first cell seen from an interior start pose.

    The cell is clipped by the half-plane ahead of p0 (an arc from p0 turning less than pi never
    goes behind it); the chord through p0 acts as the entry portal, and the exit portal is clipped
    to its part ahead of p0 too (a start near the exit edge, heading up to 30 deg off its normal,
    can have one end of the portal behind it). Returns (left (S, 4), right (S, 4)) segments, the
    left chain starting at the (clipped) portal's left end and the right chain ending at its right
    end, or a failure reason string.
    """
    poly = corridor.polygons[0]
    if not _inside_convex(poly, p0):
        return "the start point is not inside the first cell (after the margin)"
    d0 = int(corridor.directions[0])
    u = np.array([math.cos(th0), math.sin(th0)])
    f = (poly - p0) @ u
    left_end, right_end = d0, (d0 - 1) % 6  # vertices of the exit edge
    if f[left_end] <= 0.0 and f[right_end] <= 0.0:
        return "the start heading does not face the first portal"

    def walk(order):
        pts = [poly[order[0]]]
        for a, b in zip(order[:-1], order[1:]):
            if f[b] >= 0.0:
                pts.append(poly[b])
                continue
            t = f[a] / (f[a] - f[b])
            pts.append(poly[a] + t * (poly[b] - poly[a]))
            break
        return np.array(pts)

    def clip_point():
        a, b = poly[right_end], poly[left_end]
        return a + f[right_end] / (f[right_end] - f[left_end]) * (b - a)

    # L_exit, counter-clockwise, to the chord; or only the portal's clipped left end
    left = walk([(d0 + i) % 6 for i in range(6)]) if f[left_end] > 0.0 else clip_point()[None, :]
    # chord, counter-clockwise, to R_exit; or only the portal's clipped right end
    right = walk([(d0 - 1 - i) % 6 for i in range(6)])[::-1] if f[right_end] > 0.0 else clip_point()[None, :]
    return _as_segs(left), _as_segs(right)


def _as_segs(poly: np.ndarray) -> np.ndarray:
    if len(poly) == 1:
        poly = np.concatenate([poly, poly])
    return np.concatenate([poly[:-1], poly[1:]], axis=1)


def sample_arcs(arcs: np.ndarray, spacing: float) -> tuple[np.ndarray, ...]:
    """Samples (s, x, y, yaw, kappa) every <= ``spacing`` m along arcs (K, 5), ends included.

    The curvature at a joint is the one of the following piece.
    """
    arcs = np.asarray(arcs, dtype=float)
    L = arcs[:, 4]
    n = np.maximum(np.ceil(L / spacing).astype(np.int64), 1)
    idx = np.repeat(np.arange(len(arcs)), n)
    start = np.concatenate([[0], np.cumsum(n)[:-1]])
    j = np.arange(int(n.sum())) - np.repeat(start, n)
    t = L[idx] * j / n[idx]
    # append the end of the last piece
    idx = np.concatenate([idx, [len(arcs) - 1]])
    t = np.concatenate([t, [L[-1]]])
    x0, y0, th0, k = arcs[idx, 0], arcs[idx, 1], arcs[idx, 2], arcs[idx, 3]
    S, C = _sin_cos_terms(k, t)
    c, s = np.cos(th0), np.sin(th0)
    x = x0 + c * S - s * C
    y = y0 + s * S + c * C
    yaw = th0 + k * t
    s_along = np.concatenate([[0.0], np.cumsum(L)])[idx] + t
    return s_along, x, y, yaw, k.copy()


def _sin_cos_terms(k: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stable (sin(kt)/k, (1-cos(kt))/k), (t, 0) where k == 0."""
    kt = k * t
    safe = np.where(k == 0.0, 1.0, k)
    S = np.where(k == 0.0, t, np.sin(kt) / safe)
    C = np.where(k == 0.0, 0.0, 2.0 * np.sin(0.5 * kt) ** 2 / safe)
    return S, C


def weighted_median_abs_kappa(arcs: np.ndarray) -> float:
    """Length-weighted median of |kappa| over arcs (K, 5) (the paper's primitive cost measure)."""
    if len(arcs) == 0 or arcs[:, 4].sum() <= 0:
        return 0.0
    a = np.abs(arcs[:, 3])
    order = np.argsort(a, kind="stable")
    cum = np.cumsum(arcs[order, 4])
    return float(a[order][np.searchsorted(cum, 0.5 * cum[-1])])


@dataclass(frozen=True)
class _Frame:
    """A grid path in the frame of its first cell, in units of r_c (centre at 0, unrotated layout
    with r_c = 1), so that the result does not depend on the layout's origin, rotation or scale,
    or on where the path lies in the grid: start point p0 (2,), yaw th0, corridor, kmax = r_c/r_min,
    and the world transform (first centre, rotation, r_c)."""

    cells: np.ndarray
    p0: np.ndarray
    th0: float
    corridor: Corridor
    kmax: float
    centre0: np.ndarray
    rot: float
    unit: float


def _frame(
    layout: Layout, cells: np.ndarray, r_min: float, start_pose: tuple[float, float, float] | None, margin: float | None
) -> _Frame:
    c = as_cells(cells)
    if not (math.isfinite(r_min) and r_min > 0):
        raise ValueError(f"r_min must be positive, got {r_min!r}")
    delta = DEFAULT_MARGIN_FRACTION * layout.r_c if margin is None else float(margin)
    if len(c) == 0:
        raise RibbonError("a grid path needs at least one cell")
    centre0 = layout.cell_to_world(c[:1])[0]
    rot = layout.rotation
    unit = layout.r_c
    cr, sr = math.cos(rot), math.sin(rot)
    local = Layout(1.0)
    if start_pose is None:
        p0 = np.zeros(2)
    else:
        pw = np.array([float(start_pose[0]), float(start_pose[1])]) - centre0
        if not np.all(np.isfinite(pw)) or not math.isfinite(float(start_pose[2])):
            raise ValueError("start_pose must be finite")
        p0 = np.array([cr * pw[0] + sr * pw[1], -sr * pw[0] + cr * pw[1]]) / unit
    # a start closer to its cell's edges than the margin shrinks the margin (to half its distance)
    ang = np.radians(60.0 * np.arange(6))
    room = 1.0 - float(np.max(np.cos(ang) * p0[0] + np.sin(ang) * p0[1]))
    corridor = build_corridor(local, c - c[0], min(delta / unit, 0.5 * max(room, 0.0)))
    if start_pose is None:
        th0 = float(local.direction_angle(int(corridor.directions[0]))) if len(c) > 1 else 0.0
    else:
        th0 = float(start_pose[2]) - rot
    return _Frame(c, p0, th0, corridor, unit / r_min, centre0, rot, unit)


def _run_dp(
    fr: _Frame,
    goal_yaw: float | None,
    goal_yaw_tolerance: float,
    min_extension: float,
    passes: tuple[DPSettings, ...],
) -> tuple[SmoothResult | None, tuple]:
    """RibbonDP over a path of >= 2 cells, the passes in order until one succeeds.

    Returns (failure SmoothResult, ()) or (None, (body arcs, cost, end pose, passes run)) in the
    frame's units. A dead end names the furthest portal any pass dead-ended at.
    """
    corridor = fr.corridor
    chains = _start_chains(corridor, fr.p0, fr.th0)
    if isinstance(chains, str):
        return _failure(chains, 0, 0), ()
    lsegs, nl, rsegs, nr = _kernel_chains(corridor, *chains)
    portals = corridor.portals[:, ::-1, :].reshape(-1, 4).copy()  # (right x, y, left x, y)
    portals[0, :2] = chains[1][-1, 2:]  # the first portal, clipped to its part ahead of the start
    portals[0, 2:] = chains[0][0, :2]
    normals = np.asarray(Layout(1.0).direction_angle(corridor.directions), dtype=float)
    gy = 0.0 if goal_yaw is None else float(goal_yaw) - fr.rot
    status, fail, body, cost, end = _k.OK, -1, None, 0.0, None
    n_run = 0
    furthest = -1  # the furthest portal any pass dead-ended at
    for settings in passes:
        n_run += 1
        status, fail, body, cost, end = _k.ribbon_dp(
            lsegs, nl, rsegs, nr, portals, normals, float(fr.p0[0]), float(fr.p0[1]), fr.th0, fr.kmax,
            settings.n_samples, settings.n_pos, settings.n_head, settings.n_central, settings.split, gy,
            float(goal_yaw_tolerance), goal_yaw is not None, corridor.polygons[-1], min_extension,
        )  # fmt: skip
        if status == _k.OK:
            break
        if status == _k.DEAD_END:
            furthest = max(furthest, int(fail))
    if status == _k.DEAD_END:
        # the passes discretise differently, so each may dead-end elsewhere: report the furthest
        # (every pass then fails on every path that begins with the cells up to it)
        return _failure(
            f"no arc with |kappa| <= 1/r_min reaches portal {furthest} (cells {furthest} -> {furthest + 1})",
            furthest, furthest, n_run,
        ), ()  # fmt: skip
    if status == _k.NO_GOAL_STATE:
        return _failure(
            "no crossing of the last portal leads into the goal cell"
            + (" with the goal yaw within the tolerance" if goal_yaw is not None else ""),
            len(fr.cells) - 1, int(fail), n_run,
        ), ()  # fmt: skip
    return None, (body, cost, end, n_run)


def first_blocked_portal(
    layout: Layout,
    cells: np.ndarray,
    r_min: float,
    *,
    start_pose: tuple[float, float, float] | None = None,
    margin: float | None = None,
    passes: tuple[DPSettings, ...] = DEFAULT_PASSES,
) -> int | None:
    """The first portal of a grid path that no arc spline from the start pose reaches, or None.

    Same arguments as :func:`smooth`. Runs the very computation :func:`smooth` runs on the cells'
    portals, without the goal conditions: when this returns j, every DP pass dead-ends at portal
    j or before, so ``smooth`` fails on every grid path that begins with ``cells[:j + 2]`` (a
    pass's DP up to a portal depends only on the cells up to it); None means some pass crosses
    every portal (the path's first cells are drivable; a longer path may still fail later).
    Portal j joins cells j and j + 1.
    """
    fr = _frame(layout, cells, r_min, start_pose, margin)
    if len(fr.cells) < 2:
        return None
    fail, _ = _run_dp(fr, None, 0.0, 0.0, passes)
    return None if fail is None else int(fail.failed_portal)


def smooth(
    layout: Layout,
    cells: np.ndarray,
    r_min: float,
    *,
    start_pose: tuple[float, float, float] | None = None,
    goal_yaw: float | None = None,
    goal_yaw_tolerance: float = DEFAULT_GOAL_YAW_TOLERANCE,
    sample_spacing: float | None = None,
    margin: float | None = None,
    passes: tuple[DPSettings, ...] = DEFAULT_PASSES,
) -> SmoothResult:
    """Smooth a grid path into a G1 path of arcs and straights inside its cells.

    ``cells`` (N, 2) consecutive neighbours; ``r_min`` (m) the minimum turning radius, so
    |kappa| <= 1/r_min; ``start_pose`` (x, y, yaw) in the first cell, default its centre heading
    along the first step; ``goal_yaw`` (rad) the requested final heading within
    ``goal_yaw_tolerance`` (free when None); ``sample_spacing`` (m, default r_c/4) of the output
    samples; ``margin`` (m, default 0.01 r_c) the inward safety margin of the cell edges that are
    not portals (reduced to half the start point's distance to its cell's edges when that is
    smaller); ``passes`` the DP discretisations tried in order.

    Returns a SmoothResult: ``ok`` with the path, or the reason and the cell/portal where the
    smoother dead-ended. Raises planner.ribbon.RibbonError for cells that are not a grid path
    and ValueError for bad numbers.
    """
    spacing = 0.25 * layout.r_c if sample_spacing is None else float(sample_spacing)
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"sample_spacing must be positive, got {sample_spacing!r}")
    fr = _frame(layout, cells, r_min, start_pose, margin)
    c, p0, th0, corridor, unit = fr.cells, fr.p0, fr.th0, fr.corridor, fr.unit
    local = Layout(1.0)

    n_run = 0
    if len(c) == 1:
        if not _inside_convex(corridor.polygons[0], p0):
            return _failure("the start point is not inside the first cell (after the margin)", 0, None)
        end = np.array([p0[0], p0[1], th0])
        body = np.zeros((0, 5))
        cost = 0.0
    else:
        fail, out = _run_dp(fr, goal_yaw, goal_yaw_tolerance, MIN_EXTENSION_FRACTION * local.r_c, passes)
        if fail is not None:
            return fail
        body, cost, end, n_run = out

    # straight extension into the goal cell: towards the centre's foot point, well inside
    u = np.array([math.cos(end[2]), math.sin(end[2])])
    t_exit = _k._ray_exit(corridor.polygons[-1], end[0], end[1], u[0], u[1])
    foot = float((local.cell_to_world(c[-1:] - c[0])[0] - end[:2]) @ u)
    ext = float(np.clip(foot, 0.25 * t_exit, 0.75 * t_exit))
    body = body[body[:, 4] > 0.0]  # the unused second arc of cells without an S-bend
    arcs = np.concatenate([body, [[end[0], end[1], end[2], 0.0, ext]]], axis=0)
    # back to the world frame
    cr, sr = math.cos(fr.rot), math.sin(fr.rot)
    x, y = arcs[:, 0] * unit, arcs[:, 1] * unit
    arcs[:, 0] = fr.centre0[0] + cr * x - sr * y
    arcs[:, 1] = fr.centre0[1] + sr * x + cr * y
    arcs[:, 2] += fr.rot
    arcs[:, 3] /= unit
    arcs[:, 4] *= unit
    cost /= unit
    ext *= unit

    s, x, y, yaw, kappa = sample_arcs(arcs, spacing)
    path = SmoothPath(arcs=arcs, s=s, x=x, y=y, yaw=yaw, kappa=kappa)
    return SmoothResult(
        ok=True,
        path=path,
        bending_energy=float(cost),
        median_abs_kappa=weighted_median_abs_kappa(arcs),
        max_abs_kappa=float(np.abs(arcs[:, 3]).max()),
        passes=n_run,
        end_extension=ext,
    )


def _kernel_chains(corridor: Corridor, left0: np.ndarray, right0: np.ndarray):
    """Flat chain arrays for the kernel over the cells with an exit (all but the last)."""
    n = corridor.n_cells - 1
    lsegs = corridor.left_segments[:n].reshape(n, MAX_CHAIN_SEGMENTS, 4).copy()
    rsegs = corridor.right_segments[:n].reshape(n, MAX_CHAIN_SEGMENTS, 4).copy()
    nl = corridor.n_left[:n].copy()
    nr = corridor.n_right[:n].copy()
    lsegs[0, :] = 0.0
    rsegs[0, :] = 0.0
    lsegs[0, : len(left0)] = left0
    rsegs[0, : len(right0)] = right0
    nl[0] = len(left0)
    nr[0] = len(right0)
    return lsegs, nl, rsegs, nr
