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
from .results import Certificate, Endpoint, PlanResult, Pose, SearchResult, SmoothPath, Status
from .search import grid_path_of, search
from .smoothing import DEFAULT_GOAL_YAW_TOLERANCE, SmoothResult, smooth
from .start_prefixes import StartPrefixes, blocked_cell, start_prefixes, start_variants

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


def _number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def _resolve(
    grid: HexGrid, spec: EndpointSpec, yaw: float | None, what: str
) -> tuple[tuple[int, int], Pose | None, float | None]:
    """(cell, world pose or None, yaw or None) of a start/goal given as a cell or a world Pose."""
    if isinstance(spec, Pose):
        if not (_number(spec.x) and _number(spec.y) and math.isfinite(spec.x) and math.isfinite(spec.y)):
            raise _BadInput(f"{what} pose must be finite, got {spec!r}")
        cell = grid.layout.world_to_cell(np.array([[spec.x, spec.y]]))[0]
        y = yaw if yaw is not None else spec.yaw
        if y is not None and not (_number(y) and math.isfinite(y)):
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


@dataclasses.dataclass(frozen=True)
class _Request:
    """A validated plan() call: endpoints resolved to cells, the model resolved, the keyword
    arguments of the search, smoother and certificate gathered."""

    grid: HexGrid
    start: tuple[int, int]
    start_pose: Pose | None
    start_yaw: float | None
    p0: tuple[float, float]  # where the smooth path starts: the pose's point, else the cell centre
    goal: Endpoint
    goal_yaw: float | None
    model: MotionModel
    r_min: float
    search_kw: dict
    smooth_kw: dict
    certify_kw: dict
    max_research: int
    trace: bool


def _request(grid, start, goal, *, r_min, start_yaw, goal_yaw, model, cost_table, w_n, w_kappa, heuristic,
             timeout_s, sample_spacing, obstacles, footprint_radius, max_research, trace,
             goal_yaw_tolerance) -> _Request:  # fmt: skip
    """plan()'s arguments checked and resolved; raises _BadInput with the message for the user."""
    if not isinstance(grid, HexGrid):
        raise _BadInput(f"grid must be a HexGrid, got {type(grid).__name__}")
    if not (_number(r_min) and math.isfinite(r_min) and r_min > 0):
        raise _BadInput(f"r_min must be a positive number, got {r_min!r}")
    if sample_spacing is not None and not (_number(sample_spacing) and math.isfinite(sample_spacing)
                                           and sample_spacing > 0):  # fmt: skip
        raise _BadInput(f"sample_spacing must be positive, got {sample_spacing!r}")
    if isinstance(max_research, bool) or not isinstance(max_research, int) or max_research < 0:
        raise _BadInput(f"max_research must be an integer >= 0, got {max_research!r}")
    for name, v in (("start_yaw", start_yaw), ("goal_yaw", goal_yaw)):
        if v is not None and not (_number(v) and math.isfinite(v)):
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
    layout = grid.layout
    goal_d = None if g_yaw is None else int(layout.nearest_direction(g_yaw))
    if start_pose is not None:
        p0 = (start_pose.x, start_pose.y)
    else:
        centre = layout.cell_to_world(np.array([start_c]))[0]
        p0 = (float(centre[0]), float(centre[1]))
    return _Request(
        grid, start_c, start_pose, s_yaw, p0, Endpoint(goal_c, goal_d, goal_pose), g_yaw, mm, float(r_min),
        search_kw=dict(
            goal_direction=goal_d, model=model, cost_table=cost_table, w_n=w_n, w_kappa=w_kappa,
            heuristic=heuristic, timeout_s=timeout_s,
        ),
        smooth_kw=dict(goal_yaw=g_yaw, goal_yaw_tolerance=goal_yaw_tolerance, sample_spacing=sample_spacing),
        certify_kw=dict(
            goal_yaw=g_yaw, goal_yaw_tolerance=goal_yaw_tolerance, obstacles=obstacles,
            footprint_radius=footprint_radius,
        ),
        max_research=max_research, trace=trace,
    )  # fmt: skip


class _Planning:
    """One plan() call after validation: the stages with their timing, and the result builder."""

    def __init__(self, req: _Request, t_start: float, timing: dict[str, float]) -> None:
        self.req = req
        self.t_start = t_start
        self.timing = timing

    def result(self, status, message, start=None, sres=None, spath=None, cert=None, attempts=0) -> PlanResult:
        self.timing["total"] = time.perf_counter() - self.t_start
        r = self.req
        timing = dict(self.timing)
        return PlanResult(status, message, r.grid, start, r.goal, sres, spath, cert, r.r_min, timing, attempts)

    def search(self, start_d: int | None, forbidden: list[np.ndarray], with_trace: bool) -> SearchResult:
        r = self.req
        t = time.perf_counter()
        sres = search(r.grid, r.start, r.goal.cell, start_direction=start_d, trace=with_trace, forbidden=forbidden,
                      **r.search_kw)  # fmt: skip
        self.timing["search"] += time.perf_counter() - t
        return sres

    def start_filter(self, start_d: int | None) -> StartPrefixes | None:
        """planner.start_prefixes from the exact start pose, when there is one to honour (a start
        yaw, a model that tracks directions, a free start cell that is not the goal), else None."""
        r = self.req
        grid = r.grid
        if r.start_yaw is None or start_d is None or not r.model.tracks_direction:
            return None
        if r.start == r.goal.cell or not bool(grid.is_free(np.array([r.start]))[0]):
            return None
        t = time.perf_counter()
        pre = start_prefixes(
            grid, r.start, (r.p0[0], r.p0[1], float(r.start_yaw)), r.model, r.model.start_state_with_heading(start_d),
            r.r_min, depth=START_PREFIX_CELLS if r.r_min / grid.layout.r_c > C3_RATIO else None,
        )  # fmt: skip
        self.timing["start_prefixes"] = self.timing.get("start_prefixes", 0.0) + time.perf_counter() - t
        return pre

    def no_drivable_start(
        self, start_ep: Endpoint, start_d: int | None, pre: StartPrefixes, sres: SearchResult
    ) -> PlanResult | None:
        """The NO_DRIVABLE_START result when the filtered search found nothing but the unfiltered one
        finds a path (the start pose, not the map, is the problem), else None."""
        if self.search(start_d, [], False).status is not Status.OK:
            return None
        p0, yaw = self.req.p0, float(self.req.start_yaw)
        pose = f"({p0[0]:.3f}, {p0[1]:.3f}, yaw {math.degrees(yaw):.1f} deg)"
        why = (
            f"from the start pose {pose} no first step the model admits can be driven inside free cells"
            if pre.first_steps_drivable == 0
            else f"every admissible grid path begins with cells the vehicle cannot drive from its start pose {pose}"
        )
        msg = f"{NO_DRIVABLE_START}: {why} with r_min {self.req.r_min:g} m"
        return self.result(Status.SMOOTHING_FAILED, msg, start_ep, sres)

    def smooth(self, cells: np.ndarray, yaw0: float, corners: bool) -> tuple[np.ndarray, list[SmoothResult]]:
        """Smooth the plain cells, else (``corners``: with a start yaw, as in the filter) the path
        clipping a start-corner cell (planner.start_prefixes). Returns (the cells smoothed last,
        every SmoothResult tried in order; the last is ok when any is)."""
        r = self.req
        t = time.perf_counter()
        variants = start_variants(r.grid, cells) if corners and len(cells) > 1 else [cells]
        tried = []
        for smoothed in variants:
            tried.append(smooth(r.grid.layout, smoothed, r.r_min, start_pose=(r.p0[0], r.p0[1], yaw0), **r.smooth_kw))
            if tried[-1].ok:
                break
        self.timing["smooth"] += time.perf_counter() - t
        return smoothed, tried

    def certify(self, spath: SmoothPath, cells: np.ndarray, yaw0: float) -> Certificate:
        r = self.req
        t = time.perf_counter()
        cert = certify(spath, r.grid.layout, cells, r.r_min, start_pose=(r.p0[0], r.p0[1], yaw0), **r.certify_kw)
        self.timing["certify"] += time.perf_counter() - t
        return cert

    def start_yaw_for(self, sres: SearchResult) -> float:
        """The smoother's start yaw: the given one, else along the first step (the layout's
        rotation for a one-cell path)."""
        r = self.req
        if r.start_yaw is not None:
            return float(r.start_yaw)
        if len(sres.path.cells) > 1:
            return float(r.grid.layout.direction_angle(int(sres.path.directions[0])))
        return r.grid.layout.rotation

    def with_heading(self, start_d: int | None) -> PlanResult:
        """Filter the start prefixes, search, smooth and certify with this virtual start heading;
        a dead end forbids the window before the first cell the smoother could not reach and
        searches again, at most ``max_research`` times."""
        r = self.req
        start_ep = Endpoint(r.start, start_d, r.start_pose)
        pre = self.start_filter(start_d)
        forbidden: list[np.ndarray] = list(pre.forbidden) if pre is not None else []
        last_reason = ""
        sres = None
        for attempt in range(r.max_research + 1):
            sres = self.search(start_d, forbidden, r.trace)
            if sres.status is not Status.OK:
                if attempt == 0 and pre is not None and pre.forbidden and sres.status is Status.NO_VALID_PATH:
                    failed = self.no_drivable_start(start_ep, start_d, pre, sres)
                    if failed is not None:
                        return failed
                if attempt == 0:
                    return self.result(sres.status, sres.message, start_ep, sres)
                return self.result(
                    Status.SMOOTHING_FAILED,
                    f"no smoothable grid path after {attempt} re-search(es); last smoother failure: {last_reason}",
                    start_ep, sres, attempts=attempt,
                )  # fmt: skip
            cells = sres.path.cells
            yaw0 = self.start_yaw_for(sres)
            smoothed, tried = self.smooth(cells, yaw0, corners=pre is not None)
            sm = tried[-1]
            if not sm.ok:
                last_reason = tried[0].reason
                # the first cell the smoother could not reach (the furthest over the variants; a
                # corner variant has one more cell before the path's cell 1); a goal-yaw failure
                # blames the goal cell
                blocked = max(
                    len(cells) - 1 if t.failed_portal is None
                    else min(blocked_cell(t.failed_portal, corner=k > 0), len(cells) - 1)
                    for k, t in enumerate(tried)
                )  # fmt: skip
                forbidden.append(_window_before(cells, blocked, r.model.history_cells))
                continue
            if len(tried) > 1:
                sres = dataclasses.replace(sres, path=grid_path_of(smoothed))
            cert = self.certify(sm.path, smoothed, yaw0)
            if not cert.ok:
                return self.result(
                    Status.SMOOTHING_FAILED, "certificate failed: " + "; ".join(cert.reasons),
                    start_ep, sres, sm.path, cert, attempt,
                )  # fmt: skip
            return self.result(Status.OK, "ok", start_ep, sres, sm.path, cert, attempt)
        return self.result(
            Status.SMOOTHING_FAILED,
            f"the smoother failed on {r.max_research + 1} grid paths; last: {last_reason}",
            start_ep, sres, attempts=r.max_research,
        )  # fmt: skip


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
    too large for any rule is INVALID_INPUT). The remaining keywords go to planner.search.search
    (``timeout_s`` is the budget of each search).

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
    try:
        req = _request(
            grid, start, goal, r_min=r_min, start_yaw=start_yaw, goal_yaw=goal_yaw, model=model,
            cost_table=cost_table, w_n=w_n, w_kappa=w_kappa, heuristic=heuristic, timeout_s=timeout_s,
            sample_spacing=sample_spacing, obstacles=obstacles, footprint_radius=footprint_radius,
            max_research=max_research, trace=trace, goal_yaw_tolerance=goal_yaw_tolerance,
        )  # fmt: skip
    except _BadInput as exc:
        timing["total"] = time.perf_counter() - t_start
        r = float(r_min) if _number(r_min) else math.nan  # r_min itself may be what is wrong
        return PlanResult(Status.INVALID_INPUT, str(exc), grid, None, None, None, None, None, r, timing)
    run = _Planning(req, t_start, timing)
    layout = req.grid.layout
    start_d = None if req.start_yaw is None else int(layout.nearest_direction(req.start_yaw))
    first = run.with_heading(start_d)
    if req.start_yaw is None or not first.message.startswith(NO_DRIVABLE_START):
        return first
    # the yaw lies between two hex directions; the nearest one's windows may start with cells the
    # exact pose cannot drive (the derived rules' strict start windows assume the vehicle is at
    # most a few degrees off its history), so the other adjacent direction gets its turn
    offset = math.remainder(float(req.start_yaw) - float(layout.direction_angle(start_d)), 2 * math.pi)
    other = run.with_heading((start_d + (1 if offset >= 0 else -1)) % 6)
    chosen = other if other.ok else first
    return dataclasses.replace(chosen, timing={**timing, "total": time.perf_counter() - t_start})
