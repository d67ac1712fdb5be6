"""Obstacles: the raw obstacle geometry of a map, and exact Euclidean distance to it.

Either world obstacle points ``(N, 2)`` (with the world rectangle they are known to cover) or an
:class:`OccupancyRaster` whose OCCUPIED squares are obstacles; with ``unknown="occupied"`` the
UNKNOWN squares and everything outside the raster rectangle are obstacles too, with
``unknown="free"`` they are not. Rasterisation and inflation read this value; the smoother's
certificate uses :meth:`Obstacles.distance` for its clearance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from .errors import InvalidObstacles
from .grid import CellState
from .raster import OccupancyRaster

UNKNOWN_POLICIES = ("occupied", "free")
_HALF_DIAGONAL = math.sqrt(0.5)  # centre-to-corner distance of a unit square
_K_STEPS = (8, 64, 512)  # square centres examined per round before falling back to a ball query


@dataclass(frozen=True, eq=False)  # arrays: identity equality
class Obstacles:
    """Obstacle geometry of one map; build it with :meth:`from_points` or :meth:`from_raster`.

    ``points`` (N, 2) world metres with ``bounds = (xmin, ymin, xmax, ymax)``, or ``raster`` with the
    ``unknown`` policy ("occupied" or "free"). Exactly one of ``points`` / ``raster`` is set.
    """

    points: np.ndarray | None = None
    bounds: tuple[float, float, float, float] | None = None
    raster: OccupancyRaster | None = None
    unknown: str = "occupied"

    def __post_init__(self) -> None:
        if (self.points is None) == (self.raster is None):
            raise InvalidObstacles("give exactly one of points or raster")
        if self.unknown not in UNKNOWN_POLICIES:
            raise InvalidObstacles(f"unknown must be one of {UNKNOWN_POLICIES}, got {self.unknown!r}")
        if self.points is not None:
            p = np.array(self.points, dtype=float, copy=True)
            if p.size == 0:
                p = p.reshape(0, 2)
            if p.ndim != 2 or p.shape[1] != 2:
                raise InvalidObstacles(f"points must have shape (N, 2), got {p.shape}")
            if not np.all(np.isfinite(p)):
                bad = int(np.count_nonzero(~np.isfinite(p).all(axis=1)))
                raise InvalidObstacles(f"{bad} obstacle points are not finite (filter NaN/inf first)")
            p.setflags(write=False)
            object.__setattr__(self, "points", p)
            b = self.bounds
            if b is None:
                if len(p) == 0:
                    raise InvalidObstacles("empty point set needs explicit bounds")
                b = (*p.min(axis=0), *p.max(axis=0))
            if len(b) != 4 or not all(math.isfinite(v) for v in b) or b[0] > b[2] or b[1] > b[3]:
                raise InvalidObstacles(f"bounds must be finite (xmin, ymin, xmax, ymax), got {b!r}")
            object.__setattr__(self, "bounds", tuple(float(v) for v in b))
        elif self.bounds is not None:
            raise InvalidObstacles("bounds apply only to obstacle points")

    @classmethod
    def from_points(cls, xy: np.ndarray, bounds: tuple[float, float, float, float] | None = None) -> "Obstacles":
        """Obstacle points (N, 2) world metres; ``bounds`` (xmin, ymin, xmax, ymax) default to theirs.

        Raises InvalidObstacles for non-finite points, a bad shape or bad bounds.
        """
        return cls(points=np.asarray(xy, dtype=float), bounds=bounds)

    @classmethod
    def from_raster(cls, raster: OccupancyRaster, unknown: str = "occupied") -> "Obstacles":
        """OCCUPIED raster squares are obstacles; UNKNOWN squares and the outside follow ``unknown``."""
        if not isinstance(raster, OccupancyRaster):
            raise InvalidObstacles(f"raster must be an OccupancyRaster, got {type(raster).__name__}")
        return cls(raster=raster, unknown=unknown)

    @property
    def unknown_is_obstacle(self) -> bool:
        return self.unknown == "occupied"

    def obstacle_mask(self) -> np.ndarray:
        """Raster squares that are obstacles under the unknown policy, bool (rows, cols)."""
        if self.raster is None:
            raise InvalidObstacles("obstacle points have no raster mask")
        s = self.raster.states
        return (s == CellState.OCCUPIED) | ((s == CellState.UNKNOWN) & self.unknown_is_obstacle)

    # --- exact distance -------------------------------------------------------------------------

    def distance(self, query_xy: np.ndarray) -> np.ndarray:
        """Euclidean distance (m) from each world query point (M, 2) to the nearest obstacle, (M,).

        Obstacles are the points, or the closed raster squares (and the outside of the raster when
        unknown counts as occupied); 0 inside an obstacle, +inf when there is none.
        Raises ValueError for non-finite query points or a bad shape.
        """
        q = np.asarray(query_xy, dtype=float)
        if q.ndim == 1 and q.size == 2:
            q = q.reshape(1, 2)
        if q.ndim != 2 or q.shape[1] != 2:
            raise ValueError(f"query points must have shape (M, 2), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("query points must be finite (got NaN or inf)")
        if self.points is not None:
            if len(self.points) == 0:
                return np.full(len(q), np.inf)
            return self._point_tree.query(q, k=1, workers=-1)[0]
        return self._raster_distance(q)

    @cached_property
    def _mask(self) -> np.ndarray:
        return self.obstacle_mask()

    @cached_property
    def _point_tree(self) -> cKDTree:
        return cKDTree(self.points)

    @cached_property
    def _boundary_squares(self) -> tuple[cKDTree | None, np.ndarray]:
        """KD-tree over the centres (pixel units) of obstacle squares that border a non-obstacle.

        The nearest obstacle point of a query outside every obstacle lies on the obstacle set's
        boundary, which is covered by squares with a non-obstacle 4-neighbour, so the others can go.
        """
        mask = self._mask
        pad = np.pad(mask, 1, constant_values=self.unknown_is_obstacle)
        interior = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        rows, cols = np.nonzero(mask & ~interior)
        centres = np.stack([cols + 0.5, rows + 0.5], axis=1).astype(float)
        return (cKDTree(centres) if len(centres) else None), centres

    def _raster_distance(self, q: np.ndarray) -> np.ndarray:
        raster = self.raster
        res = raster.resolution_m
        h, w = raster.shape
        p = raster.world_to_frame(q) / res  # pixel units
        out = np.full(len(p), np.inf)
        inside = (p[:, 0] >= 0) & (p[:, 0] <= w) & (p[:, 1] >= 0) & (p[:, 1] <= h)
        if self.unknown_is_obstacle:
            # distance to the complement of the raster rectangle (0 on and beyond its border)
            d_out = np.minimum(np.minimum(p[:, 0], w - p[:, 0]), np.minimum(p[:, 1], h - p[:, 1]))
            out = np.where(inside, d_out, 0.0)
        col = np.clip(np.floor(p[:, 0]).astype(np.int64), 0, w - 1)
        row = np.clip(np.floor(p[:, 1]).astype(np.int64), 0, h - 1)
        out[inside & self._mask[row, col]] = 0.0
        tree, centres = self._boundary_squares
        todo = np.nonzero(out > 0)[0]
        if tree is None or len(todo) == 0:
            return out * res
        best = out[todo].copy()
        unsure = np.arange(len(todo))
        # Along long walls many centres tie with the nearest, so widen k geometrically for the
        # queries that are still undecided instead of paying a Python-level ball query for each.
        for k in _K_STEPS:
            k = min(k, len(centres))
            pt = p[todo[unsure]]
            dc, idx = tree.query(pt, k=k, workers=-1)
            dc, idx = dc.reshape(len(pt), k), idx.reshape(len(pt), k)
            best[unsure] = np.minimum(_square_distance(pt[:, None, :], centres[idx]).min(axis=1), best[unsure])
            if k == len(centres):
                break
            # a square can beat `best` only if its centre is within best + half a diagonal
            unsure = unsure[dc[:, -1] < best[unsure] + _HALF_DIAGONAL]
            if len(unsure) == 0:
                break
        else:
            pt = p[todo[unsure]]
            balls = tree.query_ball_point(pt, best[unsure] + _HALF_DIAGONAL, workers=-1)
            counts = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
            has = counts > 0
            if has.any():
                cand = np.concatenate([b for b in balls if b]).astype(np.int64)
                owner = np.repeat(np.nonzero(has)[0], counts[has])
                d = _square_distance(pt[owner], centres[cand])
                starts = np.concatenate([[0], np.cumsum(counts[has])[:-1]])
                best[unsure[has]] = np.minimum(best[unsure[has]], np.minimum.reduceat(d, starts))
        out[todo] = best
        return out * res


def _square_distance(p: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Distance from points to closed unit squares with the given centres (broadcasting)."""
    d = np.maximum(np.abs(p - centres) - 0.5, 0.0)
    return np.hypot(d[..., 0], d[..., 1])
