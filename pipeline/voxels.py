"""Streaming voxel accumulation of point clouds: bounded memory, one pass, centroid per voxel.

A cloud is transformed (4x4) and inserted point by point into an open-addressing hash table keyed
by the voxel index (21 bits per axis, so +-2^20 voxels = +-52 km at 5 cm); each voxel keeps the
sum of its points (integer micrometres: exact, no float drift over millions of points) and their
count, so the result is the voxel centroid, as open3d's
``voxel_down_sample`` computes it. Memory is proportional to the number of occupied voxels (the
map), never to the number of points (the log).

Why not ``open3d.geometry.PointCloud.voxel_down_sample`` per message: on this machine it runs at
~1 M points/s (plus a copy into a ``Vector3dVector``), a fifth of the ingest target; the fused
numba kernel here decodes the strided PointCloud2 field views, transforms and inserts in one pass
(see tools/bench_ingest.py, which measures both). open3d is still used downstream for the optional
statistical outlier removal.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1
_EMPTY = -1


@njit(cache=True)
def _hash(key: int, mask: int) -> int:
    # Fibonacci-style mixing (int64 multiplication wraps; the constant is 0x9E3779B97F4A7C15 as a
    # signed value). A locality-preserving slot (ix + stride * iy ...) was tried: linear probing
    # then clusters and 5 cm maps got 2.5x slower.
    h = key * -7046029254386353131
    h ^= h >> 31
    return h & mask


@njit(cache=True)
def _insert(table, used, x, y, z, m, inv_voxel, limit):  # pragma: no cover - numba
    """Insert points (x[i], y[i], z[i]) transformed by m into ``table`` rows
    [key, sum x, sum y, sum z (micrometres), count]; stops early (returns the index reached) once
    ``used`` reaches ``limit`` so the caller can grow the table. Non-finite and out-of-range
    points are skipped."""
    cap_mask = table.shape[0] - 1
    n = x.shape[0]
    last_key = -2
    s = 0
    for i in range(n):
        px, py, pz = float(x[i]), float(y[i]), float(z[i])
        if not (np.isfinite(px) and np.isfinite(py) and np.isfinite(pz)):
            continue
        wx = m[0, 0] * px + m[0, 1] * py + m[0, 2] * pz + m[0, 3]
        wy = m[1, 0] * px + m[1, 1] * py + m[1, 2] * pz + m[1, 3]
        wz = m[2, 0] * px + m[2, 1] * py + m[2, 2] * pz + m[2, 3]
        ix = int(np.floor(wx * inv_voxel)) + _OFFSET
        iy = int(np.floor(wy * inv_voxel)) + _OFFSET
        iz = int(np.floor(wz * inv_voxel)) + _OFFSET
        if ix < 0 or iy < 0 or iz < 0 or ix > _MASK or iy > _MASK or iz > _MASK:
            continue
        key = ix | (iy << _BITS) | (iz << (2 * _BITS))
        if key != last_key:  # consecutive lidar points often share a voxel: skip the probe
            if used[0] >= limit:
                return i
            s = _hash(key, cap_mask)
            while True:
                k = table[s, 0]
                if k == key:
                    break
                if k == _EMPTY:
                    table[s, 0] = key
                    used[0] += 1
                    break
                s = (s + 1) & cap_mask
            last_key = key
        table[s, 1] += int(round(wx * 1e6))
        table[s, 2] += int(round(wy * 1e6))
        table[s, 3] += int(round(wz * 1e6))
        table[s, 4] += 1
    return n


@njit(cache=True)
def _rehash(table, new_table):  # pragma: no cover - numba
    mask = new_table.shape[0] - 1
    for i in range(table.shape[0]):
        k = table[i, 0]
        if k == _EMPTY:
            continue
        s = _hash(k, mask)
        while new_table[s, 0] != _EMPTY:
            s = (s + 1) & mask
        for j in range(5):
            new_table[s, j] = table[i, j]


def _native(a: np.ndarray) -> np.ndarray:
    """numba needs native byte order; a big-endian field view is converted (one copy)."""
    return a if a.dtype.isnative else a.astype(a.dtype.newbyteorder("="))


class VoxelAccumulator:
    """Accumulates points into voxels of side ``voxel_m``; :meth:`points` returns the centroids."""

    def __init__(self, voxel_m: float, initial_capacity: int = 1 << 16) -> None:
        if not (voxel_m > 0 and np.isfinite(voxel_m)):
            raise ValueError(f"voxel size must be positive, got {voxel_m}")
        self.voxel_m = float(voxel_m)
        cap = 1 << max(4, int(initial_capacity - 1).bit_length())
        self._alloc(cap)
        self._used = np.zeros(1, dtype=np.int64)
        self.points_in = 0

    def _alloc(self, cap: int) -> None:
        # one 40-byte row per slot (key, sums in integer micrometres, count): a probe touches one
        # row instead of a key array plus a sums array, which halves the cache misses
        self._table = np.zeros((cap, 5), dtype=np.int64)
        self._table[:, 0] = _EMPTY

    def __len__(self) -> int:
        return int(self._used[0])

    @property
    def nbytes(self) -> int:
        """Memory held by the table (bytes)."""
        return self._table.nbytes

    def _grow(self) -> None:
        table = self._table
        self._alloc(2 * table.shape[0])
        _rehash(table, self._table)

    def add_xyz(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, matrix: np.ndarray | None = None) -> None:
        """Insert points given as three 1-D arrays (any numeric dtype, may be strided views),
        transformed by the 4x4 ``matrix`` (identity if None). Non-finite points are skipped."""
        x, y, z = (_native(np.asarray(v).reshape(-1)) for v in (x, y, z))
        m = np.eye(4) if matrix is None else np.ascontiguousarray(matrix, dtype=np.float64)
        start = 0
        n = x.shape[0]
        self.points_in += n
        while start < n:
            limit = self._table.shape[0] // 2  # load factor <= 0.5 keeps linear probing short
            done = _insert(self._table, self._used,
                           x[start:], y[start:], z[start:], m, 1.0 / self.voxel_m, limit)
            start += done
            if start < n:
                self._grow()

    def add_points(self, points: np.ndarray, matrix: np.ndarray | None = None) -> None:
        """Insert (N, 3) points, transformed by ``matrix``."""
        p = np.asarray(points)
        self.add_xyz(p[:, 0], p[:, 1], p[:, 2], matrix)

    def points(self) -> np.ndarray:
        """Voxel centroids (M, 3) float64, in key order of the table (deterministic for a given input)."""
        rows = self._table[self._table[:, 0] != _EMPTY]
        return rows[:, 1:4] / (1e6 * rows[:, 4:5])
