"""Brute-force shapely oracle for rasterisation and inflation (independent of the numba kernels).

Every hexagon is a shapely polygon from ``Layout.corners``; every raster square a polygon from the
raster's own frame transform. Overlap means positive intersection area; the inflation blocks a
hexagon whose distance to an obstacle polygon is < radius.
"""

from __future__ import annotations

import numpy as np
import shapely

from hexgrid import CellState, Layout, OccupancyRaster

AREA_TOL = 1e-12  # m^2: below this an intersection is a touch


def hexagons(layout: Layout, q0: int, r0: int, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Cells (N, 2) of the region, row-major, and their shapely hexagons (N,)."""
    rows, cols = np.mgrid[0:height, 0:width]
    cells = np.stack([cols.ravel() + q0, rows.ravel() + r0], axis=1)
    return cells, shapely.polygons(layout.corners(cells))


def squares(raster: OccupancyRaster) -> np.ndarray:
    """Shapely polygons of every raster square, shape (rows, cols)."""
    h, w = raster.shape
    rows, cols = np.mgrid[0:h, 0:w]
    base = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(float)
    unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    frame = (base[:, None, :] + unit[None]) * raster.resolution_m
    world = raster.frame_to_world(frame.reshape(-1, 2)).reshape(-1, 4, 2)
    return shapely.polygons(world).reshape(h, w)


def raster_states(raster: OccupancyRaster, layout: Layout, region, radius: float, unknown: str) -> np.ndarray:
    """Oracle states (height, width) of rasterise (radius 0) + inflate for a raster."""
    q0, r0, width, height = region
    _, hexes = hexagons(layout, q0, r0, width, height)
    sq = squares(raster).ravel()
    st = raster.states.ravel()
    rect = shapely.Polygon(raster.corners_world())
    overlap = shapely.area(shapely.intersection(hexes[:, None], sq[None, :])) > AREA_TOL
    in_rect = shapely.area(shapely.intersection(hexes, rect))
    out_area = shapely.area(hexes) - in_rect
    occ = (overlap & (st == CellState.OCCUPIED)[None]).any(axis=1)
    unk = (overlap & (st == CellState.UNKNOWN)[None]).any(axis=1) | (out_area > AREA_TOL)
    states = np.full(len(hexes), CellState.FREE, dtype=np.uint8)
    states[unk] = CellState.UNKNOWN
    states[occ] = CellState.OCCUPIED
    states[in_rect <= AREA_TOL] = CellState.OUTSIDE
    if radius > 0:
        obstacle = st == CellState.OCCUPIED
        if unknown == "occupied":
            obstacle |= st == CellState.UNKNOWN
        free = np.nonzero(states == CellState.FREE)[0]
        d = np.full(len(free), np.inf)
        if obstacle.any():
            d = shapely.distance(hexes[free][:, None], sq[obstacle][None, :]).min(axis=1)
        if unknown == "occupied":  # the outside of the raster is an obstacle too
            d = np.minimum(d, shapely.distance(hexes[free], rect.exterior))
        states[free[d < radius]] = CellState.OCCUPIED
    return states.reshape(height, width)


def point_states(points: np.ndarray, bounds, layout: Layout, region, radius: float) -> np.ndarray:
    """Oracle states for obstacle points: containing cell occupied, centre-in-bounds free."""
    q0, r0, width, height = region
    cells, hexes = hexagons(layout, q0, r0, width, height)
    centres = layout.cell_to_world(cells)
    x0, y0, x1, y1 = bounds
    inside = (centres[:, 0] >= x0) & (centres[:, 0] <= x1) & (centres[:, 1] >= y0) & (centres[:, 1] <= y1)
    states = np.where(inside, CellState.FREE, CellState.OUTSIDE).astype(np.uint8)
    if len(points):
        pts = shapely.points(points)
        d = shapely.distance(hexes[:, None], pts[None, :])
        contains = (d == 0).any(axis=1)
        states[contains] = CellState.OCCUPIED
        if radius > 0:
            near = d.min(axis=1) < radius
            states[near & (states == CellState.FREE)] = CellState.OCCUPIED
    return states.reshape(height, width)


def random_raster(seed: int, rows: int, cols: int, res: float, origin, p_occ: float, p_unk: float) -> OccupancyRaster:
    """A raster of independent random squares with the given occupied / unknown probabilities."""
    u = np.random.default_rng(seed).random((rows, cols))
    states = np.where(u < p_occ, CellState.OCCUPIED, np.where(u < p_occ + p_unk, CellState.UNKNOWN, CellState.FREE))
    return OccupancyRaster(states.astype(np.uint8), res, origin)
