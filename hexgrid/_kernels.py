"""Numba kernels of rasterisation and inflation; the Python layer validates and builds their inputs.

Raster kernels work in the raster's pixel frame (one unit = one raster square; square (row, col)
is ``[col, col+1] x [row, row+1]``). A hexagon dilated by the radius rho (the rounded hexagon
K = hexagon + disc(rho)) meets the squares of one row band ``[j, j+1]`` exactly in the column
interval given by K's x-extent inside the band, so "any obstacle within distance < rho" is one
summed-area-table lookup per band. rho = 0 gives the positive-area overlap rule.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numba import njit, prange

from .grid import CellState

# numba tries its TBB threading layer first and, when the installed TBB is older than it needs,
# warns on stderr in every fresh process; OpenMP or numba's own workqueue run these kernels just
# as well. An explicit user choice (environment) is left alone.
if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

#: Pixels; a contact within rounding error of a touch is a touch (so grid-aligned hexagons whose
#: edges lie on raster lines do not pick up the neighbouring squares by rounding noise).
EPS = 1e-9

F_OCC, F_UNK, F_OUT, F_IN = 1, 2, 4, 8  # scan flags: occupied / unknown / outside / inside seen

FREE = np.uint8(CellState.FREE)
OCCUPIED = np.uint8(CellState.OCCUPIED)
UNKNOWN = np.uint8(CellState.UNKNOWN)
OUTSIDE = np.uint8(CellState.OUTSIDE)


@njit(cache=True, parallel=True)
def summed_area(states: np.ndarray, sat: np.ndarray, shift: int) -> None:
    """Fill ``sat`` (h+1, w+1), zeroed, with the summed-area table of OCCUPIED and UNKNOWN squares.

    Both counts share one unsigned word: OCCUPIED in the low ``shift`` bits, UNKNOWN above, all
    modulo 2**(2*shift) (the word size). Box sums are linear, so a box's packed count decodes
    exactly whenever each of its counts is below 2**shift; the caller picks a word wide enough for
    the largest box it queries (uint32 with shift 16 halves the memory traffic of uint64).
    """
    h, w = states.shape
    unknown_one = np.int64(1) << shift
    for i in prange(h):
        acc = np.int64(0)
        for j in range(w):
            s = states[i, j]
            if s == 1:
                acc += 1
            elif s == 2:
                acc += unknown_one
            sat[i + 1, j + 1] = acc
    block = 512
    for b in prange((w + block - 1) // block):
        j0 = 1 + b * block
        j1 = min(w + 1, j0 + block)
        for i in range(2, h + 1):
            for j in range(j0, j1):
                sat[i, j] += sat[i - 1, j]


@njit(cache=True, inline="always")
def _box(sat, r0, r1, c0, c1, shift):
    """(occupied, unknown) counts of squares rows r0..r1, columns c0..c1 (inclusive, in the raster)."""
    v = (np.uint64(sat[r1 + 1, c1 + 1]) - np.uint64(sat[r0, c1 + 1])
         - np.uint64(sat[r1 + 1, c0]) + np.uint64(sat[r0, c0]))
    low = (np.uint64(1) << np.uint64(shift)) - np.uint64(1)
    return v & low, (v >> np.uint64(shift)) & low


@njit(cache=True)
def _x_right(y, offx, offy, nx, ny, rho):
    """Largest x of the rounded hexagon (centre at 0) on the line at height y (inside its y-range)."""
    best = -np.inf
    for k in range(6):
        dy = y - offy[k]
        if abs(dy) <= rho + EPS:
            best = max(best, offx[k] + math.sqrt(max(rho * rho - dy * dy, 0.0)))
        k1 = (k + 1) % 6
        ay = offy[k] + rho * ny[k]
        by = offy[k1] + rho * ny[k]
        if ay != by and min(ay, by) - EPS <= y <= max(ay, by) + EPS:
            ax = offx[k] + rho * nx[k]
            bx = offx[k1] + rho * nx[k]
            t = min(max((y - ay) / (by - ay), 0.0), 1.0)
            best = max(best, ax + t * (bx - ax))
    return best


@njit(cache=True)
def _band_x_max(y0, y1, offx, offy, nx, ny, rho, kx, ymin, ymax):
    """Largest x of the rounded hexagon (centre at 0) within heights [y0, y1]."""
    lo = min(max(y0, ymin), ymax)
    hi = min(max(y1, ymin), ymax)
    yk = offy[kx]
    if lo <= yk <= hi:  # the band holds the rightmost corner
        return offx[kx] + rho
    # x_right is concave in y: the best height is the band end nearest the rightmost corner
    return _x_right(lo if yk < lo else hi, offx, offy, nx, ny, rho)


@njit(cache=True)
def _scan(cx, cy, offx, offy, nx, ny, rho, kx, sat, shift, h, w, stop):
    """Flags F_* of the squares within distance < rho of the hexagon (overlap for rho = 0).

    Stops at the first band whose flags intersect ``stop``.
    """
    ymax = offy.max() + rho
    ymin = -ymax
    flags = 0
    for j in range(int(math.floor(cy + ymin + EPS)), int(math.ceil(cy + ymax - EPS))):
        yl0 = j - cy
        xr = cx + _band_x_max(yl0, yl0 + 1.0, offx, offy, nx, ny, rho, kx, ymin, ymax)
        # the hexagon is centrally symmetric: the left extent is the mirrored band's right extent
        xl = cx - _band_x_max(-yl0 - 1.0, -yl0, offx, offy, nx, ny, rho, kx, ymin, ymax)
        c0 = int(math.floor(xl + EPS))
        c1 = int(math.ceil(xr - EPS)) - 1
        if c1 < c0:
            continue
        if j < 0 or j >= h or c0 < 0 or c1 >= w:
            flags |= F_OUT
        if 0 <= j < h:
            a = max(c0, 0)
            b = min(c1, w - 1)
            if a <= b:
                flags |= F_IN
                n_occ, n_unk = _box(sat, j, j, a, b, shift)
                if n_occ:
                    flags |= F_OCC
                if n_unk:
                    flags |= F_UNK
        if flags & stop:
            break
    return flags


@njit(cache=True)
def _box_flags(x0, x1, y0, y1, sat, shift, h, w):
    """Flags F_* of the squares meeting the closed box [x0, x1] x [y0, y1] (pixel units)."""
    c0 = int(math.floor(x0 + EPS))
    c1 = int(math.ceil(x1 - EPS)) - 1
    r0 = int(math.floor(y0 + EPS))
    r1 = int(math.ceil(y1 - EPS)) - 1
    flags = 0
    if c0 < 0 or r0 < 0 or c1 >= w or r1 >= h:
        flags |= F_OUT
    a, b = max(c0, 0), min(c1, w - 1)
    ra, rb = max(r0, 0), min(r1, h - 1)
    if a <= b and ra <= rb:
        flags |= F_IN
        n_occ, n_unk = _box(sat, ra, rb, a, b, shift)
        if n_occ:
            flags |= F_OCC
        if n_unk:
            flags |= F_UNK
    return flags


@njit(cache=True)
def _inside_flags(cx, cy, radius, sat, shift, h, w):
    """Flags F_* of what lies wholly inside three boxes inscribed in the disc (cx, cy, radius).

    A square wholly inside the closed disc overlaps (with positive area) every open convex set
    whose closure holds the disc, so these squares certainly meet the (rounded) hexagon.
    F_OUT / F_IN: a box covers some area outside / inside the raster.
    """
    flags = 0
    for hx, hy in ((0.7071, 0.7071), (0.92, 0.38), (0.38, 0.92)):  # hx^2 + hy^2 < 1
        x0, x1 = cx - hx * radius, cx + hx * radius
        y0, y1 = cy - hy * radius, cy + hy * radius
        if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
            flags |= F_OUT
        if x0 < w and x1 > 0 and y0 < h and y1 > 0:
            flags |= F_IN
        c0, c1 = max(int(math.ceil(x0)), 0), min(int(math.floor(x1)), w) - 1
        r0, r1 = max(int(math.ceil(y0)), 0), min(int(math.floor(y1)), h) - 1
        if c0 <= c1 and r0 <= r1:
            n_occ, n_unk = _box(sat, r0, r1, c0, c1, shift)
            if n_occ:
                flags |= F_OCC
            if n_unk:
                flags |= F_UNK
    return flags


@njit(cache=True, parallel=True)
def classify_raster(base, e_q, e_r, offx, offy, nx, ny, apothem, rho, sat, shift, h, w,
                    unknown_blocks, out):
    """Rasterise (and, for rho > 0, inflate) every cell of ``out`` (height, width) in place.

    ``base`` is cell (q0, r0)'s centre and ``e_q``, ``e_r`` the axial steps, all in pixels;
    ``offx``/``offy`` the corner offsets, ``nx``/``ny`` the outward normals of edge k (corner k to
    k+1), ``apothem`` and ``rho`` in pixels; ``sat``/``shift`` from :func:`summed_area`.
    Cheap box tests settle most cells; only cells near obstacles pay for the exact band scan.
    """
    height, width = out.shape
    kx = int(np.argmax(offx))
    bx = offx.max()
    by = offy.max()
    block_stop = F_OCC | ((F_UNK | F_OUT) if unknown_blocks else 0)
    for row in prange(height):
        for col in range(width):
            cx = base[0] + col * e_q[0] + row * e_r[0]
            cy = base[1] + col * e_q[1] + row * e_r[1]
            # --- rasterise: positive-area overlap with the hexagon ---
            f = _box_flags(cx - bx, cx + bx, cy - by, cy + by, sat, shift, h, w)
            if not f & F_IN:
                out[row, col] = OUTSIDE
                continue
            if f != F_IN:  # the bounding box sees something other than free squares
                g = _inside_flags(cx, cy, apothem, sat, shift, h, w)
                if g & F_OCC:
                    out[row, col] = OCCUPIED
                    continue
                if not f & F_OCC and (g & F_UNK or (g & F_OUT and g & F_IN)):
                    out[row, col] = UNKNOWN
                    continue
                f = _scan(cx, cy, offx, offy, nx, ny, 0.0, kx, sat, shift, h, w, F_OCC)
                if not f & F_IN:
                    out[row, col] = OUTSIDE
                    continue
                if f & F_OCC:
                    out[row, col] = OCCUPIED
                    continue
                if f & (F_UNK | F_OUT):
                    out[row, col] = UNKNOWN
                    continue
            out[row, col] = FREE
            if rho <= 0.0:
                continue
            # --- inflate: any obstacle within distance < rho blocks the cell ---
            f = _box_flags(cx - bx - rho, cx + bx + rho, cy - by - rho, cy + by + rho, sat, shift, h, w)
            if not f & block_stop:
                continue
            if _inside_flags(cx, cy, apothem + rho, sat, shift, h, w) & block_stop:
                out[row, col] = OCCUPIED
                continue
            if _scan(cx, cy, offx, offy, nx, ny, rho, kx, sat, shift, h, w, block_stop) & block_stop:
                out[row, col] = OCCUPIED


@njit(cache=True)
def point_hex_distance(dx, dy, apothem):
    """Distance from a point at (dx, dy) from a pointy-top hexagon's centre to the hexagon (0 inside)."""
    x = abs(dx)
    y = abs(dy)
    half = apothem / math.sqrt(3.0)  # half the side length: corner 0 sits at (apothem, half)
    if x <= apothem and 0.5 * x + 0.5 * math.sqrt(3.0) * y <= apothem:
        return 0.0
    # the folded point's nearest boundary lies on edge x = apothem or on corner 0 -> corner 1
    d0 = math.hypot(x - apothem, max(y - half, 0.0))
    ex, ey = -apothem, half  # corner 1 (0, 2*half) minus corner 0
    t = min(max(((x - apothem) * ex + (y - half) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
    d1 = math.hypot(x - apothem - t * ex, y - half - t * ey)
    return min(d0, d1)


@njit(cache=True)
def inflate_points(local, cells, offsets, apothem, rho, q0, r0, out):
    """Mark FREE cells of ``out`` OCCUPIED when within distance < rho of a point.

    ``local`` (N, 2) are the points in the layout's unrotated frame (relative to its origin),
    ``cells`` (N, 2) their cells, ``offsets`` (K, 2) the axial offsets of candidate cells.
    """
    height, width = out.shape
    s3 = math.sqrt(3.0)
    for i in range(local.shape[0]):
        for k in range(offsets.shape[0]):
            q = cells[i, 0] + offsets[k, 0]
            r = cells[i, 1] + offsets[k, 1]
            row = r - r0
            col = q - q0
            if row < 0 or row >= height or col < 0 or col >= width or out[row, col] != FREE:
                continue
            dx = local[i, 0] - 2.0 * apothem * (q + 0.5 * r)
            dy = local[i, 1] - s3 * apothem * r
            if point_hex_distance(dx, dy, apothem) < rho:
                out[row, col] = OCCUPIED
