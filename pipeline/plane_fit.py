"""RANSAC plane fit for the ground of an accumulated cloud (pipeline.mapping.ground_height).

Why not open3d's ``segment_plane``: importing open3d costs ~1.2 s per process on this machine
(``import open3d`` pulls in its plotly / dash visualisation stack), which was 40 % of a
``hexpath plan`` of a 2 MB cloud log and is paid again by every batch worker; the fit itself is
a few tens of milliseconds either way. open3d is still what reads .pcd / .ply files and removes
statistical outliers (both optional paths).

The fit: ``iterations`` candidate planes through three points drawn with a seeded generator
(reproducible maps), each scored by its inlier count (|signed distance| <= ``distance``; the
first best candidate wins ties), then refined by a least-squares plane through the best
candidate's inliers (the smallest principal axis of their covariance).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _best_candidate(points, triples, distance):  # pragma: no cover - numba
    """Index of the candidate plane (through points[triples[i]]) with the most inliers, and that
    count; -1 when every triple is degenerate (collinear or repeated points)."""
    best, best_count = -1, -1
    n = points.shape[0]
    for i in range(triples.shape[0]):
        a, b, c = points[triples[i, 0]], points[triples[i, 1]], points[triples[i, 2]]
        ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        vx, vy, vz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if norm <= 1e-12:
            continue
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        d = -(nx * a[0] + ny * a[1] + nz * a[2])
        count = 0
        for k in range(n):
            if abs(nx * points[k, 0] + ny * points[k, 1] + nz * points[k, 2] + d) <= distance:
                count += 1
        if count > best_count:
            best, best_count = i, count
    return best, best_count


def _distinct_triples(rng: np.random.Generator, n: int, count: int) -> np.ndarray:
    """(count, 3) int64 rows of three distinct indices in [0, n), n >= 3, each row uniform."""
    i = rng.integers(0, n, count)
    j = (i + 1 + rng.integers(0, n - 1, count)) % n
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    k = rng.integers(0, n - 2, count)  # the k-th index that is neither i nor j
    k += k >= lo
    k += k >= hi
    return np.stack([i, j, k], axis=1)


def _plane_through(points: np.ndarray) -> np.ndarray:
    """Least-squares plane (a, b, c, d), unit normal, through (N, 3) points, N >= 3."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    normal = vt[-1]
    return np.append(normal, -float(normal @ centroid))


def fit_plane_ransac(
    points: np.ndarray, distance: float, iterations: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray] | None:
    """The dominant plane of (N, 3) float points: (plane (4,) = a, b, c, d with a unit normal, so
    that a x + b y + c z + d is the signed distance in the points' units; inlier indices (K,)
    int64 within ``distance`` of it), or None when N < 3 or every sampled triple is degenerate.

    ``iterations`` >= 1 candidate triples are drawn with ``numpy.random.default_rng(seed)``.
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {p.shape}")
    if iterations < 1 or not distance > 0:
        raise ValueError(f"need iterations >= 1 and distance > 0, got {iterations}, {distance}")
    if len(p) < 3:
        return None
    triples = _distinct_triples(np.random.default_rng(seed), len(p), iterations)
    best, _ = _best_candidate(p, triples, float(distance))
    if best < 0:
        return None
    plane = _plane_through(p[triples[best]])
    inliers = np.flatnonzero(np.abs(p @ plane[:3] + plane[3]) <= distance)
    if len(inliers) >= 3:
        refined = _plane_through(p[inliers])
        if np.isfinite(refined).all():
            plane = refined
            inliers = np.flatnonzero(np.abs(p @ plane[:3] + plane[3]) <= distance)
    return plane, inliers
