"""Path metrics, one code path for every peer.

Each peer hands over a point sequence of its path: exact curve samples at gaps below
``max_spacing`` where it has a curve (OMPL's Dubins interpolation, hexpath's arcs via
:func:`arc_points`), the vertices for polylines. :func:`path_metrics` subdivides every longer
segment to at most ``max_spacing`` (default 0.05 m, vertices kept; exact for polylines, and a curve
sampled too coarsely would show chord artefacts), then measures:

- length: sum of segment lengths;
- max |kappa|: discrete (Menger) curvature of every three consecutive samples, 4 * area / (a b c),
  i.e. the inverse radius of the circle through them; exact for samples on a circle, infinite-ish
  (2 sin(turn) / chord) at a polyline corner;
- kappa_ok: max |kappa| <= (1 + KAPPA_TOLERANCE) / r_min;
- cusps: samples where the travel direction turns by more than 90 degrees between consecutive
  segments (a reversal);
- min clearance: exact Euclidean distance from each sample to the nearest obstacle pixel square
  (and to the map's outside), 0 inside an obstacle;
- collision_free: the pixel containing every sample (resampled at <= res / 2) is "centre allowed"
  for the footprint (the re-check of every final path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from .scenarios import MapRaster

#: Relative slack on kappa <= 1/r_min for discrete estimates (floating point and sample placement).
KAPPA_TOLERANCE = 0.01
DEFAULT_SPACING_M = 0.05
MIN_SEGMENT_M = 1e-6


@dataclass(frozen=True)
class PathMetrics:
    length_m: float
    max_abs_kappa: float
    kappa_ok: bool
    cusps: int
    min_clearance_m: float
    clearance_ok: bool  # min clearance >= footprint - res/sqrt(2) (pixel-centre checking slack)
    collision_free: bool  # every sample at <= res/2 lies on a centre-allowed pixel
    start_error_m: float
    goal_error_m: float


def densify(xy: np.ndarray, max_spacing: float = DEFAULT_SPACING_M) -> np.ndarray:
    """Points (N, 2) with every segment subdivided evenly so no gap exceeds ``max_spacing``; the
    original vertices are kept (a polyline corner stays a sample). Segments shorter than
    ``MIN_SEGMENT_M`` are dropped (duplicate vertices would make the discrete curvature undefined)."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return p.copy()
    seg = np.diff(p, axis=0)
    L = np.hypot(seg[:, 0], seg[:, 1])
    keep = np.concatenate([[True], L > MIN_SEGMENT_M])
    p = p[keep]
    seg = np.diff(p, axis=0)
    L = np.hypot(seg[:, 0], seg[:, 1])
    n = np.maximum(np.ceil(L / max_spacing).astype(np.int64), 1)
    idx = np.repeat(np.arange(len(seg)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    out = p[idx] + seg[idx] * frac[:, None]
    return np.vstack([out, p[-1:]])


def arc_points(arcs: np.ndarray, max_spacing: float = DEFAULT_SPACING_M) -> np.ndarray:
    """Exact samples (M, 2) of a chain of arcs / straight pieces ``arcs`` (K, 5) rows
    (x0, y0, yaw0, kappa, length), every piece sampled at <= ``max_spacing`` including its ends."""
    pts = []
    for x0, y0, yaw0, k, length in np.asarray(arcs, dtype=float).reshape(-1, 5):
        n = max(int(math.ceil(length / max_spacing)), 1)
        s = np.linspace(0.0, length, n + 1)
        if abs(k) < 1e-12:
            x, y = x0 + s * math.cos(yaw0), y0 + s * math.sin(yaw0)
        else:
            yaw = yaw0 + k * s
            x = x0 + (np.sin(yaw) - math.sin(yaw0)) / k
            y = y0 - (np.cos(yaw) - math.cos(yaw0)) / k
        pts.append(np.stack([x, y], axis=1) if not pts else np.stack([x, y], axis=1)[1:])
    return np.vstack(pts) if pts else np.zeros((0, 2))


def path_length(xy: np.ndarray) -> float:
    d = np.diff(np.asarray(xy, dtype=float).reshape(-1, 2), axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def discrete_curvature(xy: np.ndarray) -> np.ndarray:
    """Menger curvature (1/m) at each interior sample of (N, 2) points, shape (N-2,); signed
    positive for a left turn."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        return np.zeros(0)
    a = p[1:-1] - p[:-2]
    b = p[2:] - p[1:-1]
    c = p[2:] - p[:-2]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    la, lb, lc = (np.hypot(v[:, 0], v[:, 1]) for v in (a, b, c))
    denom = la * lb * lc
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(denom > 0, 2.0 * cross / denom, 0.0)
    return k


def count_cusps(xy: np.ndarray) -> int:
    """Direction reversals: consecutive segments whose directions differ by more than 90 degrees."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    d = np.diff(p, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    d = d[n > MIN_SEGMENT_M] / n[n > MIN_SEGMENT_M, None]
    if len(d) < 2:
        return 0
    # a 90 degree grid corner has cos = 0 up to rounding: only count clearly obtuse turns
    return int(np.count_nonzero(np.einsum("ij,ij->i", d[:-1], d[1:]) < -1e-9))


class ClearanceField:
    """Exact distance from world points to the obstacle pixel squares of a raster (the outside of
    the raster counts as obstacle: a one-pixel border of squares around it)."""

    def __init__(self, raster: MapRaster) -> None:
        self.raster = raster
        padded = np.pad(raster.obstacle, 1, constant_values=True)
        # only obstacle pixels with a non-obstacle 4-neighbour can be nearest to a free point
        boundary = padded & ~ndimage.binary_erosion(padded, border_value=1)
        rows, cols = np.nonzero(boundary)
        self._centres = raster.pixel_centres(rows - 1, cols - 1)
        self._tree = cKDTree(self._centres)

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) to the nearest obstacle square for points (N, 2); 0 inside one."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        best = np.full(len(p), np.inf)
        todo = np.arange(len(p))
        # k nearest square centres; a square whose centre is farther than best + res/sqrt(2) cannot
        # be nearer, so a point is settled once its k-th centre is that far. Long walls need large
        # k (many squares at almost the same distance): grow k for the unsettled points only.
        for k in (16, 128, 1024):
            k = min(k, len(self._centres))
            best[todo], settled = self._nearest_squares(p[todo], k)
            todo = todo[~settled]
            if len(todo) == 0 or k == len(self._centres):
                break
        for i in todo:  # rare: exhaustive ball query
            cand = self._tree.query_ball_point(p[i], best[i] + self._slack)
            best[i] = self._square_distance(p[i : i + 1], self._centres[cand][None, :, :]).min()
        r, c, inside = self.raster.pixel_of(p)
        best[~inside | self.raster.obstacle[r, c]] = 0.0
        return best

    @property
    def _slack(self) -> float:
        return self.raster.resolution_m / math.sqrt(2.0)

    def _square_distance(self, p: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """Distance from points (N, 2) to squares centred at ``centres`` (N, K, 2), shape (N, K)."""
        half = 0.5 * self.raster.resolution_m
        off = np.abs(p[:, None, :] - centres)
        return np.hypot(np.maximum(off[..., 0] - half, 0.0), np.maximum(off[..., 1] - half, 0.0))

    def _nearest_squares(self, p: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        d_c, idx = self._tree.query(p, k=k)
        d_c, idx = d_c.reshape(len(p), k), idx.reshape(len(p), k)
        best = self._square_distance(p, self._centres[idx]).min(axis=1)
        return best, d_c[:, -1] >= best + self._slack


def collision_free(xy: np.ndarray, raster: MapRaster, allowed: np.ndarray) -> bool:
    """Every point of the path, resampled at <= res / 2, lies on the map in a centre-allowed pixel."""
    p = densify(xy, 0.5 * raster.resolution_m)
    r, c, inside = raster.pixel_of(p)
    return bool(np.all(inside) and np.all(allowed[r, c]))


def path_metrics(
    xy: np.ndarray,
    *,
    raster: MapRaster,
    allowed: np.ndarray,
    clearance: ClearanceField,
    r_min_m: float,
    footprint_m: float,
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    max_spacing: float = DEFAULT_SPACING_M,
) -> PathMetrics:
    """All metrics of one path (points (N, 2) in the map frame, metres)."""
    dense = densify(xy, max_spacing)
    kappa = discrete_curvature(dense)
    max_k = float(np.abs(kappa).max()) if len(kappa) else 0.0
    clear = float(clearance.distance(dense).min())
    return PathMetrics(
        length_m=path_length(dense),
        max_abs_kappa=max_k,
        kappa_ok=max_k <= (1.0 + KAPPA_TOLERANCE) / r_min_m,
        cusps=count_cusps(dense),
        min_clearance_m=clear,
        clearance_ok=clear >= footprint_m - raster.resolution_m / math.sqrt(2.0),
        collision_free=collision_free(dense, raster, allowed),
        start_error_m=float(math.hypot(dense[0, 0] - start[0], dense[0, 1] - start[1])),
        goal_error_m=float(math.hypot(dense[-1, 0] - goal[0], dense[-1, 1] - goal[1])),
    )


def percentile(values: list[float], q: float) -> float:
    """Linear-interpolated percentile of a non-empty list (numpy's default method)."""
    return float(np.percentile(np.asarray(values, dtype=float), q))
