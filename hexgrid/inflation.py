"""Inflation by the vehicle's footprint radius: a cell stays FREE only if the whole hexagon keeps
at least the radius from every obstacle.

Obstacles are the points, or the OCCUPIED raster squares (closed squares) and, with
``unknown="occupied"``, the UNKNOWN squares and the area outside the raster. The test is exact:
the distance between the hexagon and each square, via the rounded hexagon (hexagon dilated by the
radius) meeting the squares row band by row band (see ``_kernels``), or the exact point-to-hexagon
distance for points. Distances within rounding (1e-9 raster squares) of the radius count as
equal to it, so a hexagon exactly at the radius from an obstacle stays free.
"""

from __future__ import annotations

import math

from .errors import InvalidRadius
from .grid import HexGrid
from .layout import Layout
from .obstacles import Obstacles
from .rasterization import Region, hex_states


def inflate(obstacles: Obstacles, layout: Layout, radius_m: float, region: Region | None = None) -> HexGrid:
    """Rasterise and inflate: FREE iff FREE under ``rasterize`` and every point of the hexagon is at
    least ``radius_m`` (m) from every obstacle.

    Cells blocked only by the inflation become OCCUPIED; other cells keep their rasterised state
    (OCCUPIED / UNKNOWN / OUTSIDE). Radius 0 gives :func:`rasterize`'s result.
    Raises InvalidRadius for a negative or non-finite radius, InvalidRegion for a bad region.
    """
    try:
        rho = float(radius_m)
    except (TypeError, ValueError):
        raise InvalidRadius(radius_m) from None
    if not (math.isfinite(rho) and rho >= 0.0):
        raise InvalidRadius(radius_m)
    return hex_states(obstacles, layout, region, rho)
