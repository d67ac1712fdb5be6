"""OccupancyRaster: a square-cell occupancy image in the world, as nav_msgs/OccupancyGrid lays it out."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidRaster
from .grid import CellState


@dataclass(frozen=True)
class OccupancyRaster:
    """Square cells of side ``resolution_m``.

    ``states[row, col]`` holds CellState codes FREE / OCCUPIED / UNKNOWN. Cell (row, col) covers
    ``[col, col+1] x [row, row+1] * resolution_m`` in the raster frame, whose origin is the outer
    corner of cell (0, 0) at world pose ``origin = (x, y, yaw)`` (OccupancyGrid's ``info.origin``):
    +col along the frame's x axis, +row along its y axis.
    """

    states: np.ndarray
    resolution_m: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        s = np.asarray(self.states)
        if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 1:
            raise InvalidRaster(f"raster must be a non-empty 2-D array, got shape {s.shape}")
        if not np.issubdtype(s.dtype, np.integer) or (s.size and (s.min() < 0 or s.max() > CellState.UNKNOWN)):
            raise InvalidRaster("raster values must be CellState codes FREE=0, OCCUPIED=1, UNKNOWN=2")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise InvalidRaster(f"resolution must be a positive finite number, got {self.resolution_m!r}")
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise InvalidRaster(f"origin must be finite (x, y, yaw), got {self.origin!r}")
        s = np.ascontiguousarray(s, dtype=np.uint8)
        s.setflags(write=False)
        object.__setattr__(self, "states", s)
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))
        object.__setattr__(self, "resolution_m", float(self.resolution_m))

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.states.shape[0]), int(self.states.shape[1])

    def frame_to_world(self, xy: np.ndarray) -> np.ndarray:
        """Points in the raster frame (metres) to world coordinates, shape (N, 2)."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.stack([x0 + c * p[:, 0] - s * p[:, 1], y0 + s * p[:, 0] + c * p[:, 1]], axis=1)

    def world_to_frame(self, xy: np.ndarray) -> np.ndarray:
        """World points to the raster frame (metres), shape (N, 2)."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        p = np.asarray(xy, dtype=float).reshape(-1, 2) - (x0, y0)
        return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)

    def corners_world(self) -> np.ndarray:
        """The raster rectangle's four corners in world coordinates, shape (4, 2)."""
        h, w = self.shape
        res = self.resolution_m
        return self.frame_to_world(np.array([[0, 0], [w * res, 0], [w * res, h * res], [0, h * res]]))
