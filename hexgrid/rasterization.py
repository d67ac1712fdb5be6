"""Rasterisation: obstacle points or an occupancy raster -> a HexGrid of cell states.

Raster rule (conservative): a hexagon is OCCUPIED if it overlaps an OCCUPIED square with positive
area; else UNKNOWN if it overlaps an UNKNOWN square or the area outside the raster; FREE only if
every square it overlaps is FREE; OUTSIDE if it does not overlap the raster at all. A contact
within rounding (1e-9 raster squares) of a touch counts as a touch, not an overlap.

Points rule: the cell containing a point is OCCUPIED; the other cells whose centre lies inside
the points' bounds are FREE; the rest OUTSIDE.
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels
from .errors import InvalidObstacles, InvalidRegion
from .grid import CellState, HexGrid
from .layout import Layout, hex_distance
from .obstacles import Obstacles

#: Refuse regions above this many cells before allocating (a 2e8-cell grid is 200 MB of states).
MAX_REGION_CELLS = 200_000_000

#: Largest count a 16-bit field of the packed summed-area table holds; boxes whose area may exceed
#: it (large radius relative to the raster resolution) use 32-bit fields.
PACK16_MAX_COUNT = (1 << 16) - 1

Region = tuple[int, int, int, int]


def region_for(obstacles: Obstacles, layout: Layout) -> Region:
    """The axial parallelogram ``(q0, r0, width, height)`` covering the obstacles' rectangle.

    The rectangle is the raster's, or the points' bounds; one extra cell on every side covers the
    hexagons that stick out of it. Raises InvalidRegion when it exceeds MAX_REGION_CELLS.
    """
    if obstacles.raster is not None:
        corners = obstacles.raster.corners_world()
    else:
        x0, y0, x1, y1 = obstacles.bounds
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    frac = layout.world_to_fractional(corners)
    lo = np.floor(frac.min(axis=0)) - 1
    hi = np.ceil(frac.max(axis=0)) + 1
    region = (int(lo[0]), int(lo[1]), int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
    return _checked_region(region)


def _checked_region(region: Region) -> Region:
    if len(region) != 4 or not all(isinstance(v, (int, np.integer)) for v in region):
        raise InvalidRegion(f"region must be four integers (q0, r0, width, height), got {region!r}")
    q0, r0, width, height = (int(v) for v in region)
    if width < 1 or height < 1:
        raise InvalidRegion(f"region width and height must be >= 1, got {width}x{height}")
    cells = width * height
    if cells > MAX_REGION_CELLS:
        raise InvalidRegion(
            f"region of {width}x{height} = {cells} cells exceeds {MAX_REGION_CELLS}; "
            "use larger cells or a smaller region", cells)
    return q0, r0, width, height


def rasterize(obstacles: Obstacles, layout: Layout, region: Region | None = None) -> HexGrid:
    """Cell states of the obstacles in ``region`` (default :func:`region_for`), no inflation.

    Returns a HexGrid over the axial parallelogram ``(q0, r0, width, height)``.
    Raises InvalidRegion for a malformed or oversized region, InvalidObstacles for a bad value.
    """
    return hex_states(obstacles, layout, region, 0.0)


def hex_states(obstacles: Obstacles, layout: Layout, region: Region | None, radius_m: float) -> HexGrid:
    """Rasterised states, with cells within distance < ``radius_m`` of an obstacle made OCCUPIED.

    Shared by :func:`rasterize` (radius 0) and ``inflation.inflate``; the radius is trusted here.
    """
    if not isinstance(obstacles, Obstacles):
        raise InvalidObstacles(f"obstacles must be an Obstacles value, got {type(obstacles).__name__}")
    q0, r0, width, height = region_for(obstacles, layout) if region is None else _checked_region(region)
    if obstacles.raster is not None:
        states = _raster_states(obstacles, layout, q0, r0, width, height, radius_m)
    else:
        states = _point_states(obstacles, layout, q0, r0, width, height, radius_m)
    return HexGrid(layout, q0, r0, states)


def _raster_states(obs: Obstacles, layout: Layout, q0: int, r0: int, width: int, height: int,
                   radius_m: float) -> np.ndarray:
    raster = obs.raster
    res = raster.resolution_m
    yaw = raster.origin[2]
    c, s = math.cos(-yaw), math.sin(-yaw)
    to_pixels = np.array([[c, -s], [s, c]]) @ layout.matrix / res  # axial step -> pixel offset
    base = raster.world_to_frame(layout.cell_to_world(np.array([[q0, r0]])))[0] / res
    alpha = layout.rotation - yaw  # hexagon orientation in the raster frame
    corner_ang = alpha + np.radians(30.0 + 60.0 * np.arange(6))
    normal_ang = corner_ang + math.radians(30.0)  # edge k joins corners k and k+1
    radius_px = layout.circumradius / res
    out = np.empty((height, width), dtype=np.uint8)
    h, w = raster.shape
    sat, shift = _summed_area(raster.states, 2.0 * (radius_px + radius_m / res) + 3.0)
    _kernels.classify_raster(
        np.ascontiguousarray(base), np.ascontiguousarray(to_pixels[:, 0]),
        np.ascontiguousarray(to_pixels[:, 1]),
        radius_px * np.cos(corner_ang), radius_px * np.sin(corner_ang),
        np.cos(normal_ang), np.sin(normal_ang),
        layout.r_c / res, radius_m / res, sat, shift, h, w,
        obs.unknown_is_obstacle, out)
    return out


def _summed_area(states: np.ndarray, max_box_side: float) -> tuple[np.ndarray, int]:
    """The packed summed-area table and its field width for boxes up to ``max_box_side`` squares."""
    h, w = states.shape
    fits16 = max_box_side * max_box_side < PACK16_MAX_COUNT
    sat = np.zeros((h + 1, w + 1), dtype=np.uint32 if fits16 else np.uint64)
    shift = 16 if fits16 else 32
    _kernels.summed_area(states, sat, shift)
    return sat, shift


def _point_states(obs: Obstacles, layout: Layout, q0: int, r0: int, width: int, height: int,
                  radius_m: float) -> np.ndarray:
    x0, y0, x1, y1 = obs.bounds
    q = np.arange(q0, q0 + width, dtype=float)[None, :]
    r = np.arange(r0, r0 + height, dtype=float)[:, None]
    m = layout.matrix
    cx = layout.origin[0] + m[0, 0] * q + m[0, 1] * r
    cy = layout.origin[1] + m[1, 0] * q + m[1, 1] * r
    inside = (cx >= x0) & (cx <= x1) & (cy >= y0) & (cy <= y1)
    out = np.where(inside, CellState.FREE, CellState.OUTSIDE).astype(np.uint8)
    if len(obs.points) == 0:
        return out
    cells = layout.world_to_cell(obs.points)
    col = cells[:, 0] - q0
    row = cells[:, 1] - r0
    keep = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    out[row[keep], col[keep]] = CellState.OCCUPIED
    if radius_m > 0:
        c, s = math.cos(-layout.rotation), math.sin(-layout.rotation)
        local = (obs.points - np.asarray(layout.origin)) @ np.array([[c, -s], [s, c]]).T
        _kernels.inflate_points(np.ascontiguousarray(local), cells, _candidate_offsets(layout, radius_m),
                                layout.r_c, radius_m, q0, r0, out)
    return out


def _candidate_offsets(layout: Layout, radius_m: float) -> np.ndarray:
    """Axial offsets (K, 2) of every cell that can lie within ``radius_m`` of a point in cell (0, 0).

    Such a cell's centre is within radius + 2 circumradii of cell (0, 0)'s centre.
    """
    reach = radius_m + 2.0 * layout.circumradius
    k = int(math.ceil(reach / (math.sqrt(3.0) * layout.r_c))) + 1
    span = np.arange(-k, k + 1)
    offs = np.stack(np.meshgrid(span, span, indexing="ij"), axis=-1).reshape(-1, 2)
    offs = offs[hex_distance(offs, np.zeros_like(offs)) <= k]
    unrotated = Layout(layout.r_c)
    near = np.linalg.norm(unrotated.cell_to_world(offs), axis=1) <= reach * (1 + 1e-9)
    return np.ascontiguousarray(offs[near], dtype=np.int64)

