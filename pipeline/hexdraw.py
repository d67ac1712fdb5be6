"""Drawing data shared by the MCAP, rerun and PNG writers: cell classes, Table I colours, hexagons.

Every writer shows a grid the same way: each stored cell gets a :class:`TraceState` class (the
search trace's when there is one, else the grid state's) and that class's colour from the paper's
Table I (:data:`planner.results.TRACE_COLOURS`); unknown map cells get :data:`UNKNOWN_COLOUR`.
"""

from __future__ import annotations

import numpy as np

from hexgrid import CellState, HexGrid, Layout, OccupancyRaster
from planner.results import TRACE_COLOURS, Endpoint, SearchTrace, TraceState

__all__ = [
    "UNKNOWN_CLASS",
    "UNKNOWN_COLOUR",
    "class_colour",
    "curvature_colours",
    "raster_points",
    "grid_classes",
    "hex_triangles",
    "trace_classes",
]

#: Class code for UNKNOWN map cells (not a search state; drawn mid grey, between free and occupied).
UNKNOWN_CLASS = len(TraceState)
UNKNOWN_COLOUR = np.array((140, 140, 140), dtype=np.uint8)

#: Fan triangulation of a hexagon from corner 0: 4 triangles, corner indices (4, 3).
_FAN = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])


def class_colour(code: int) -> tuple[int, int, int]:
    """RGB (0..255) of a class code (a TraceState or :data:`UNKNOWN_CLASS`)."""
    c = UNKNOWN_COLOUR if code == UNKNOWN_CLASS else TRACE_COLOURS[int(code)]
    return int(c[0]), int(c[1]), int(c[2])


def grid_classes(grid: HexGrid) -> tuple[np.ndarray, np.ndarray]:
    """Cells of the map (N, 2) and their class codes (N,): FREE, OCCUPIED or UNKNOWN_CLASS.

    OUTSIDE cells are not part of the map and are left out.
    """
    cells = grid.cells()
    states = grid.states.ravel()  # row-major, the order of grid.cells()
    keep = states != CellState.OUTSIDE
    codes = np.select(
        [states == CellState.FREE, states == CellState.OCCUPIED],
        [TraceState.FREE, TraceState.OCCUPIED],
        UNKNOWN_CLASS,
    )
    return cells[keep], codes[keep].astype(np.int64)


def trace_classes(grid: HexGrid, trace: SearchTrace) -> tuple[np.ndarray, np.ndarray]:
    """Cells (N, 2) and TraceState codes (N,) of a search trace over ``grid``'s stored region,
    OUTSIDE map cells left out.

    Raises:
        ValueError: the trace's shape differs from the grid's.
    """
    if trace.cell_states.shape != grid.shape:
        raise ValueError(f"trace shape {trace.cell_states.shape} != grid shape {grid.shape}")
    cells = grid.cells()
    keep = grid.states.ravel() != CellState.OUTSIDE
    return cells[keep], trace.cell_states.ravel()[keep].astype(np.int64)


def hex_triangles(layout: Layout, cells: np.ndarray) -> np.ndarray:
    """Filled hexagons as a triangle list: world vertices, shape (N * 4 * 3, 2), 4 triangles per
    cell (a fan from corner 0), counter-clockwise."""
    if len(cells) == 0:
        return np.zeros((0, 2))
    corners = layout.corners(cells)  # (N, 6, 2)
    return corners[:, _FAN, :].reshape(-1, 2)


def curvature_colours(kappa: np.ndarray, kappa_max: float) -> np.ndarray:
    """RGB uint8 (N, 3) for |kappa| / kappa_max: green at 0, yellow at 0.5, red at 1 and above."""
    u = np.clip(np.abs(np.asarray(kappa, dtype=float)) / kappa_max if kappa_max > 0 else 0.0, 0.0, 1.0)
    u = np.broadcast_to(u, np.shape(kappa))
    red = np.clip(2.0 * u, 0.0, 1.0)
    green = np.clip(2.0 * (1.0 - u), 0.0, 1.0)
    rgb = np.stack([red, green * 0.8, np.zeros_like(u)], axis=-1)
    return np.round(rgb * 255).astype(np.uint8)


def raster_points(raster: OccupancyRaster, state: CellState = CellState.OCCUPIED) -> np.ndarray:
    """World centres (N, 2) of the raster cells in ``state`` (the map as points)."""
    rows, cols = np.nonzero(raster.states == state)
    frame = (np.stack([cols, rows], axis=1) + 0.5) * raster.resolution_m
    return raster.frame_to_world(frame)


def endpoint_pose(layout: Layout, ep: Endpoint) -> tuple[np.ndarray, float | None]:
    """Where to draw a start or goal: its pose (or its cell's centre) and its yaw (the pose's, else
    the direction constraint's, else None)."""
    if ep.pose is not None:
        xy = np.array([ep.pose.x, ep.pose.y])
    else:
        xy = layout.cell_to_world(np.array([ep.cell]))[0]
    yaw = ep.pose.yaw if ep.pose is not None and ep.pose.yaw is not None else (
        None if ep.direction is None else float(layout.direction_angle(ep.direction)))
    return xy, yaw
