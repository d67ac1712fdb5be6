"""hexgrid: the hex occupancy grid stage of hexpath.

World <-> axial conversion (:class:`Layout`, cube rounding), the :class:`HexGrid` of cell states,
rasterisation of obstacle points and occupancy rasters into hex cells, inflation by the vehicle's
footprint radius, and the .hexmap text format. Pure functions over numpy arrays; no file I/O.
"""

from .errors import (
    HexgridError,
    HexmapParseError,
    InvalidGrid,
    InvalidLayout,
    InvalidObstacles,
    InvalidRadius,
    InvalidRaster,
    InvalidRegion,
)
from .grid import CellState, HexGrid
from .hexmap import format_hexmap, parse_hexmap
from .inflation import inflate
from .layout import (
    DIRECTIONS,
    Hex,
    Layout,
    as_cells,
    cube_round,
    direction_between,
    hex_distance,
    neighbours,
    rotate_cells,
    turn,
)
from .obstacles import Obstacles
from .raster import OccupancyRaster
from .rasterization import MAX_REGION_CELLS, rasterize, region_for

__all__ = [
    "DIRECTIONS",
    "CellState",
    "Hex",
    "HexGrid",
    "HexgridError",
    "HexmapParseError",
    "InvalidGrid",
    "InvalidLayout",
    "InvalidObstacles",
    "InvalidRadius",
    "InvalidRaster",
    "InvalidRegion",
    "Layout",
    "MAX_REGION_CELLS",
    "Obstacles",
    "OccupancyRaster",
    "as_cells",
    "cube_round",
    "direction_between",
    "format_hexmap",
    "hex_distance",
    "inflate",
    "neighbours",
    "parse_hexmap",
    "rasterize",
    "region_for",
    "rotate_cells",
    "turn",
]
