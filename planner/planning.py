"""plan: search, then smooth, then certify (design.md sections 4 and 5).

The search returns a minimum-cost admissible grid path; the ribbon smoother fits an arc spline
inside its cells; the certificate checks the result independently. Window admissibility is
necessary but not sufficient for a long path (ribbon-and-primitives.md section 7), so when the
smoother dead-ends on a grid path the lifted state where it failed (the window of
``model.history_cells`` cells ending at the first cell it could not reach) is forbidden and the
search runs again, at most ``max_research`` times. A path whose certificate fails is never
returned as OK.

With a start yaw the vehicle starts at an exact pose, anywhere in its cell and up to 30 deg off the
hex direction the search uses as its virtual history. Before the first search, every admissible
start prefix of up to ``model.history_cells`` cells (START_PREFIX_CELLS above the c3 ratio) is
tested with the smoother from that exact pose (planner.start_prefixes) and the undrivable ones are
forbidden, so the first search returns the minimum-cost admissible path among those whose first
``model.history_cells`` cells the pose can drive and which traverse no forbidden window of a
longer undrivable start prefix (module doc of planner.start_prefixes); its smooth path may clip
one free start-corner cell (the grid path then lists it). When no such path exists but the
unfiltered search finds one, the result is SMOOTHING_FAILED with a message beginning with
:data:`NO_DRIVABLE_START`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from hexgrid import Hex, HexGrid

from .certificate import ObstacleDistance, certify
from .derived_model import auto_model
from .errors import PlannerError
from .motion_model import MotionModel, c3_model, unconstrained_model
from .primitive_costs import C3_RATIO
from .results import Endpoint, PlanResult, Pose, SearchResult, Status
from .search import grid_path_of, search
from .smoothing import DEFAULT_GOAL_YAW_TOLERANCE, smooth
from .start_prefixes import blocked_cell, start_prefixes, start_variants

EndpointSpec = Hex | Pose | Sequence[int]

#: With r_min / r_c above the c3 ratio, start prefixes up to this many cells (at least the model's
#: history) are tested from the exact start pose before the first search (planner.start_prefixes;
#: beyond the history the filter is conservative, see its module doc); at or below it, up to the
#: history. Measured (tools/feasibility_finer.py, docs/benchmarks.md "start pose"): derived rho = 5
#: (5-cell windows) certifies 93.5 % first try at 4 cells and 98.4 % at 6; c3 99.8 % at 4 cells
#: and 100 % at 6, for 2-3.5 times the filter's cost.
START_PREFIX_CELLS = 6

#: Message prefix of the SMOOTHING_FAILED results whose start pose can drive no admissible grid
#: path's first cells (planner.start_prefixes proves it; the unfiltered search found a path).
NO_DRIVABLE_START = "no drivable start"


class _BadInput(Exception):
    pass


def _resolve(grid: HexGrid, spec: EndpointSpec, yaw: float | None, what: str) -> tuple[tuple[int, int], Pose | None, float | None]:
    """(cell, world pose or None, yaw or None) of a start/goal given as a cell or a world Pose."""
    if isinstance(spec, Pose):
        if not (math.isfinite(spec.x) and math.isfinite(spec.y)):
            raise _BadInput(f"{what} pose must be finite, got {spec!r}")
        cell = grid.layout.world_to_cell(np.array([[spec.x, spec.y]]))[0]
        y = yaw if yaw is not None else spec.yaw
        if y is not None and not math.isfinite(y):
            raise _BadInput(f"{what} yaw must be finite, got {y!r}")
        return (int(cell[0]), int(cell[1])), Pose(spec.x, spec.y, y), y
    if isinstance(spec, Hex):
        return (spec.q, spec.r), None, yaw
    arr = np.asarray(spec)
    if arr.shape != (2,) or not np.issubdtype(arr.dtype, np.integer):
        raise _BadInput(f"{what} must be a Hex, an integer (q, r) pair or a Pose, got {spec!r}")
    return (int(arr[0]), int(arr[1])), None, yaw


def _window_before(cells: np.ndarray, idx: int, history: int) -> np.ndarray:
    """The lifted-state window ending at cell ``idx``: ``history`` cells, fewer at the start."""
    return cells[max(0, idx - history + 1) : idx + 1]


def plan(
    grid: HexGrid,
    start: EndpointSpec,
    goal: EndpointSpec,
    *,
    r_min: float,
    start_yaw: float | None = None,
    goal_yaw: float | None = None,
    model: str | MotionModel = "c3",
    cost_table: str | Mapping[int, float] = "curvature_penalty",
    w_n: float = 1.0,
    w_kappa: float = 5.0,
    heuristic: str = "obstacle_aware",
    timeout_s: float = 10.0,
    sample_spacing: float | None = None,
    obstacles: ObstacleDistance | None = None,
    footprint_radius: float | None = None,
    max_research: int = 8,
    trace: bool = False,
    goal_yaw_tolerance: float = DEFAULT_GOAL_YAW_TOLERANCE,
) -> PlanResult:
    """Plan a drivable path from ``start`` to ``goal`` on ``grid``.

    ``start`` / ``goal``: a cell (Hex or integer (q, r)) or a world Pose; a yaw (``start_yaw`` /
    ``goal_yaw`` in rad, or the Pose's) becomes the nearest hex direction for the search (design.md
    section 4) and the exact start yaw / the goal yaw within ``goal_yaw_tolerance`` for the
    smoother. A cell start begins at the cell centre, heading along the first step when no yaw is
    given. ``r_min`` (m) bounds the curvature; ``obstacles`` (with ``distance(xy) -> (M,)``) and
    ``footprint_radius`` (m) add the clearance check to the certificate. ``model = "auto"`` picks
    c3 for r_min / r_c <= 3.329 and a derived window rule above (planner.derived_model; a ratio
    too large for any rule is INVALID_INPUT). The remaining keywords go to planner.search.search (``timeout_s`` is the budget of each search).

    With a start yaw the first search only uses start prefixes the exact start pose can drive
    (module doc; ``timing["start_prefixes"]`` is the cost of that test), and the smooth path may
    clip a free start-corner cell, which the returned grid path then includes.

    Returns a PlanResult: OK with the grid path, smooth path and an ok certificate; a search
    failure code; SMOOTHING_FAILED when the start pose can drive no admissible path's first cells
    (message beginning with NO_DRIVABLE_START) or no grid path could be smoothed within ``max_research``
    re-searches (or a certificate failed); INVALID_INPUT for bad arguments. Never raises for
    these.
    """
    t_start = time.perf_counter()
    timing = {"search": 0.0, "smooth": 0.0, "certify": 0.0}

    def result(status, message, start_ep=None, goal_ep=None, sres=None, spath=None, cert=None, attempts=0):
        timing["total"] = time.perf_counter() - t_start
        return PlanResult(status, message, grid, start_ep, goal_ep, sres, spath, cert, float(r_min), dict(timing), attempts)

    try:
        if not isinstance(grid, HexGrid):
            raise _BadInput(f"grid must be a HexGrid, got {type(grid).__name__}")
        if isinstance(r_min, bool) or not isinstance(r_min, (int, float, np.integer, np.floating)) or not (
            math.isfinite(r_min) and r_min > 0
        ):
            raise _BadInput(f"r_min must be a positive number, got {r_min!r}")
        if sample_spacing is not None and not (math.isfinite(sample_spacing) and sample_spacing > 0):
            raise _BadInput(f"sample_spacing must be positive, got {sample_spacing!r}")
        if not isinstance(max_research, int) or max_research < 0:
            raise _BadInput(f"max_research must be an integer >= 0, got {max_research!r}")
        for name, v in (("start_yaw", start_yaw), ("goal_yaw", goal_yaw)):
            if v is not None and not math.isfinite(v):
                raise _BadInput(f"{name} must be finite, got {v!r}")
        start_c, start_pose, s_yaw = _resolve(grid, start, start_yaw, "start")
        goal_c, goal_pose, g_yaw = _resolve(grid, goal, goal_yaw, "goal")
        if isinstance(model, str) and model == "auto":
            # finer cells (planner.derived_model): c3 up to r_min/r_c = 3.329, else a derived rule
            try:
                model = auto_model(r_min / grid.layout.r_c, costs=cost_table)
            except PlannerError as exc:
                raise _BadInput(str(exc)) from None
        if isinstance(model, MotionModel):
            mm = model
        elif model == "unconstrained":
            mm = unconstrained_model()
        else:
            try:
                mm = c3_model(cost_table)
            except PlannerError:
                mm = c3_model()  # the search reports the bad cost table
        history = mm.history_cells
    except _BadInput as exc:
        return result(Status.INVALID_INPUT, str(exc))

    layout = grid.layout
    start_d = None if s_yaw is None else int(layout.nearest_direction(s_yaw))
    goal_d = None if g_yaw is None else int(layout.nearest_direction(g_yaw))
    goal_ep = Endpoint(goal_c, goal_d, goal_pose)

    if start_pose is not None:
        p0 = (start_pose.x, start_pose.y)
    else:
        centre = layout.cell_to_world(np.array([start_c]))[0]
        p0 = (float(centre[0]), float(centre[1]))

    def run_search(start_d: int | None, forbidden: list[np.ndarray], with_trace: bool) -> SearchResult:
        t = time.perf_counter()
        sres = search(
            grid, start_c, goal_c, start_direction=start_d, goal_direction=goal_d, model=model,
            cost_table=cost_table, w_n=w_n, w_kappa=w_kappa, heuristic=heuristic, timeout_s=timeout_s,
            trace=with_trace, forbidden=forbidden,
        )  # fmt: skip
        timing["search"] += time.perf_counter() - t
        return sres

    def with_heading(start_d: int | None) -> PlanResult:
        """Filter the start prefixes, search, smooth and certify with this virtual start heading."""
        start_ep = Endpoint(start_c, start_d, start_pose)
        forbidden: list[np.ndarray] = []
        pre = None
        with_pose = s_yaw is not None and start_d is not None and mm.tracks_direction
        if with_pose and start_c != goal_c and bool(grid.is_free(np.array([start_c]))[0]):
            # only start along prefixes the exact start pose can drive (planner.start_prefixes)
            t = time.perf_counter()
            pre = start_prefixes(
                grid, start_c, (p0[0], p0[1], float(s_yaw)), mm, mm.start_state_with_heading(start_d), r_min,
                depth=START_PREFIX_CELLS if r_min / layout.r_c > C3_RATIO else None,
            )  # fmt: skip
            timing["start_prefixes"] = timing.get("start_prefixes", 0.0) + time.perf_counter() - t
            forbidden.extend(pre.forbidden)
        n_prefix_forbidden = len(forbidden)
        last_reason = ""
        sres = None
        for attempt in range(max_research + 1):
            sres = run_search(start_d, forbidden, trace)
            if sres.status is not Status.OK:
                if attempt == 0 and n_prefix_forbidden and sres.status is Status.NO_VALID_PATH:
                    if run_search(start_d, [], False).status is Status.OK:
                        pose = f"({p0[0]:.3f}, {p0[1]:.3f}, yaw {math.degrees(s_yaw):.1f} deg)"
                        why = (
                            f"from the start pose {pose} no first step the model admits can be driven inside free cells"
                            if pre.first_steps_drivable == 0
                            else "every admissible grid path begins with cells the vehicle cannot drive from its "
                            f"start pose {pose}"
                        )
                        msg = f"{NO_DRIVABLE_START}: {why} with r_min {r_min:g} m"
                        return result(Status.SMOOTHING_FAILED, msg, start_ep, goal_ep, sres)
                if attempt == 0:
                    return result(sres.status, sres.message, start_ep, goal_ep, sres, attempts=attempt)
                return result(
                    Status.SMOOTHING_FAILED,
                    f"no smoothable grid path after {attempt} re-search(es); last smoother failure: {last_reason}",
                    start_ep, goal_ep, sres, attempts=attempt,
                )
            cells = sres.path.cells
            if s_yaw is not None:
                yaw0 = float(s_yaw)
            elif len(cells) > 1:
                yaw0 = float(layout.direction_angle(int(sres.path.directions[0])))
            else:
                yaw0 = layout.rotation
            t = time.perf_counter()
            # the plain cells, else (with a start yaw, as in the filter) the path clipping a
            # start-corner cell (planner.start_prefixes)
            variants = start_variants(grid, cells) if pre is not None and len(cells) > 1 else [cells]
            tried = []
            for smoothed in variants:
                sm = smooth(
                    layout, smoothed, r_min, start_pose=(p0[0], p0[1], yaw0), goal_yaw=g_yaw,
                    goal_yaw_tolerance=goal_yaw_tolerance, sample_spacing=sample_spacing,
                )  # fmt: skip
                tried.append(sm)
                if sm.ok:
                    break
            timing["smooth"] += time.perf_counter() - t
            if not sm.ok:
                last_reason = tried[0].reason
                # the first cell the smoother could not reach (the furthest over the variants; a
                # corner variant has one more cell before the path's cell 1); a goal-yaw failure
                # blames the goal cell
                blocked = max(
                    len(cells) - 1 if r.failed_portal is None
                    else min(blocked_cell(r.failed_portal, corner=k > 0), len(cells) - 1)
                    for k, r in enumerate(tried)
                )  # fmt: skip
                forbidden.append(_window_before(cells, blocked, history))
                continue
            if smoothed is not variants[0]:
                sres = dataclasses.replace(sres, path=grid_path_of(smoothed))
            t = time.perf_counter()
            cert = certify(
                sm.path, layout, smoothed, r_min, start_pose=(p0[0], p0[1], yaw0), goal_yaw=g_yaw,
                goal_yaw_tolerance=goal_yaw_tolerance, obstacles=obstacles, footprint_radius=footprint_radius,
            )  # fmt: skip
            timing["certify"] += time.perf_counter() - t
            if not cert.ok:
                return result(
                    Status.SMOOTHING_FAILED, "certificate failed: " + "; ".join(cert.reasons),
                    start_ep, goal_ep, sres, sm.path, cert, attempt,
                )  # fmt: skip
            return result(Status.OK, "ok", start_ep, goal_ep, sres, sm.path, cert, attempt)
        return result(
            Status.SMOOTHING_FAILED,
            f"the smoother failed on {max_research + 1} grid paths; last: {last_reason}",
            start_ep, goal_ep, sres, attempts=max_research,
        )

    first = with_heading(start_d)
    if s_yaw is None or not first.message.startswith(NO_DRIVABLE_START):
        return first
    # the yaw lies between two hex directions; the nearest one's windows may start with cells the
    # exact pose cannot drive (the derived rules' strict start windows assume the vehicle is at
    # most a few degrees off its history), so the other adjacent direction gets its turn
    offset = math.remainder(float(s_yaw) - float(layout.direction_angle(start_d)), 2 * math.pi)
    other = with_heading((start_d + (1 if offset >= 0 else -1)) % 6)
    chosen = other if other.ok else first
    return dataclasses.replace(chosen, timing={**timing, "total": time.perf_counter() - t_start})

