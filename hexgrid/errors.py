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
