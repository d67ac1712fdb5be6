"""Hand-made planner results for testing the output writers without the search or the smoother.

The plan: an 8 x 6 hex grid (r_c = 0.5 m, origin (1, 2), rotation 0) with a few occupied cells; a
grid path (1,2) -> (4,2) straight east, one 60 deg left step to (4,3), then east to (6,3); a smooth
path of four pieces (straight, left arc, right arc, straight) sampled every 0.1 m.
"""

from __future__ import annotations

import math

import numpy as np

from hexgrid import CellState, HexGrid, Layout
from planner.results import (
    Certificate,
    Endpoint,
    GridPath,
    PlanResult,
    Pose,
    SearchResult,
    SearchTrace,
    SmoothPath,
    Status,
    TraceState,
)

LAYOUT = Layout(0.5, origin=(1.0, 2.0), rotation=0.0)
CELLS = np.array([[1, 2], [2, 2], [3, 2], [4, 2], [4, 3], [5, 3], [6, 3]], dtype=np.int64)
DIRECTIONS = np.array([0, 0, 0, 1, 0, 0], dtype=np.int64)
TURNS = np.array([0, 0, 1, -1, 0], dtype=np.int64)
R_MIN = 1.5
SPACING = 0.1


def make_grid() -> HexGrid:
    states = np.zeros((6, 8), dtype=np.uint8)
    states[0, :] = CellState.OCCUPIED
    states[5, 2:5] = CellState.OCCUPIED
    states[4, 7] = CellState.UNKNOWN
    states[1, 0] = CellState.OUTSIDE
    return HexGrid(LAYOUT, 0, 0, states)


def sample_arcs(arcs: np.ndarray, spacing: float) -> tuple[np.ndarray, ...]:
    """Samples (s, x, y, yaw, kappa) of a chain of (x0, y0, yaw0, kappa, length) pieces."""
    out: list[tuple[float, float, float, float, float]] = []
    s0 = 0.0
    for i, (x0, y0, th0, k, length) in enumerate(arcs):
        n = max(1, math.ceil(length / spacing))
        last = i == len(arcs) - 1
        for j in range(n + 1 if last else n):
            u = length * j / n
            th = th0 + k * u
            if abs(k) < 1e-12:
                x, y = x0 + u * math.cos(th0), y0 + u * math.sin(th0)
            else:
                x = x0 + (math.sin(th) - math.sin(th0)) / k
                y = y0 - (math.cos(th) - math.cos(th0)) / k
            out.append((s0 + u, x, y, th, k))
        s0 += length
    a = np.array(out)
    return tuple(a[:, i].copy() for i in range(5))


def make_smooth() -> SmoothPath:
    k = 1.0 / 2.0  # |kappa| = 0.5 < 1/R_MIN
    pieces = [(0.0, 1.0), (k, math.pi / 6 / k), (-k, math.pi / 6 / k), (0.0, 1.2)]
    arcs = []
    x, y, th = LAYOUT.cell_to_world(CELLS[:1])[0].tolist() + [0.0]
    for kappa, length in pieces:
        arcs.append((x, y, th, kappa, length))
        th1 = th + kappa * length
        if kappa == 0.0:
            x, y = x + length * math.cos(th), y + length * math.sin(th)
        else:
            x, y = x + (math.sin(th1) - math.sin(th)) / kappa, y - (math.cos(th1) - math.cos(th)) / kappa
        th = th1
    arcs = np.array(arcs)
    s, xs, ys, yaw, kap = sample_arcs(arcs, SPACING)
    return SmoothPath(arcs=arcs, s=s, x=xs, y=ys, yaw=yaw, kappa=kap)


def make_trace(grid: HexGrid) -> SearchTrace:
    cs = np.where(grid.states == CellState.FREE, TraceState.FREE, TraceState.OCCUPIED).astype(np.uint8)
    for q, r in CELLS[1:-1]:
        cs[r, q] = TraceState.CLOSED
    cs[1, 3] = TraceState.OPEN
    cs[3, 3] = TraceState.OPEN
    cs[1, 5] = TraceState.DEAD
    cs[2, 1] = TraceState.START
    cs[3, 6] = TraceState.TARGET
    arrows = np.stack([CELLS[:-1], CELLS[1:]], axis=1)
    arrows = np.concatenate([arrows, np.array([[[3, 2], [3, 1]], [[3, 2], [3, 3]]])])
    return SearchTrace(cell_states=cs, arrows=arrows.astype(np.int64))


def make_plan() -> PlanResult:
    grid = make_grid()
    path = GridPath(
        cells=CELLS.copy(), directions=DIRECTIONS.copy(), turns=TURNS.copy(),
        primitive_ids=np.array([2, 3, 4], dtype=np.int64),
    )
    search = SearchResult(
        status=Status.OK, message="path found", path=path, cost_total=6.5, cost_cells=6.0,
        cost_curvature=0.5, expansions=42, time_s=0.0012, heuristic="obstacle_aware", model="c3",
        trace=make_trace(grid),
    )
    smooth = make_smooth()
    start_xy = LAYOUT.cell_to_world(CELLS[:1])[0]
    goal_xy = LAYOUT.cell_to_world(CELLS[-1:])[0]
    cert = Certificate(
        ok=True, max_abs_kappa=float(np.abs(smooth.kappa).max()), kappa_limit=1.0 / R_MIN,
        min_margin_to_corridor=0.05, min_clearance=None, footprint_radius=None,
        max_heading_jump=0.0, start_position_error=0.0, start_yaw_error=0.0,
        end_in_goal_cell=True, goal_yaw_error=None, length=smooth.length,
    )
    return PlanResult(
        status=Status.OK, message="ok", grid=grid,
        start=Endpoint((1, 2), 0, Pose(float(start_xy[0]), float(start_xy[1]), 0.0)),
        goal=Endpoint((6, 3), None, Pose(float(goal_xy[0]), float(goal_xy[1]), None)),
        search=search, smooth=smooth, certificate=cert, r_min=R_MIN,
        timing={"search": 0.0012, "smooth": 0.003, "grid": 0.01},
    )


def make_failed_plan() -> PlanResult:
    grid = make_grid()
    search = SearchResult(
        status=Status.NO_VALID_PATH, message="no admissible path", path=None, cost_total=math.inf,
        cost_cells=math.inf, cost_curvature=math.inf, expansions=17, time_s=0.0005,
        heuristic="euclidean", model="c3", trace=make_trace(grid),
    )
    return PlanResult(
        status=Status.NO_VALID_PATH, message="no admissible path", grid=grid,
        start=Endpoint((1, 2), None, None), goal=Endpoint((6, 3), None, None), search=search,
        smooth=None, certificate=None, r_min=R_MIN, timing={"search": 0.0005},
    )


CONFIG = {
    "vehicle": {"r_min": R_MIN, "footprint_radius": 0.3},
    "planner": {"w_n": 1.0, "w_kappa": 5.0, "heuristic": "obstacle_aware", "timeout_s": 10.0},
    "grid": {"r_c": 0.5, "rotation_deg": 0.0},
}
