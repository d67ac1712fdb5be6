"""Errors raised by hexgrid; each names what was wrong."""

from __future__ import annotations


class HexgridError(ValueError):
    """Base class of hexgrid errors."""


class InvalidLayout(HexgridError):
    """A layout parameter is unusable (non-positive or non-finite size, non-finite pose)."""


class InvalidGrid(HexgridError):
    """A grid or raster array is malformed."""


class InvalidRaster(HexgridError):
    """An occupancy raster is malformed (shape, resolution, origin, values)."""


class HexmapParseError(HexgridError):
    """A .hexmap text is malformed; carries the 1-based line and column."""

    def __init__(self, message: str, line: int, column: int = 1) -> None:
        super().__init__(f"line {line}, column {column}: {message}")
        self.line = line
        self.column = column


class InvalidObstacles(HexgridError):
    """Obstacle geometry is unusable (non-finite points, bad bounds, unknown-cell policy)."""


class InvalidRegion(HexgridError):
    """A hex region is malformed or too large to allocate; carries the requested cell count."""

    def __init__(self, message: str, cells: int | None = None) -> None:
        super().__init__(message)
        self.cells = cells


class InvalidRadius(HexgridError):
    """An inflation radius is negative or not finite; carries the value."""

    def __init__(self, radius: float) -> None:
        super().__init__(f"inflation radius must be a finite number >= 0 m, got {radius!r}")
        self.radius = radius
