"""Ribbon geometry of a grid path: portals and left/right boundary chains (ribbon-and-primitives.md 1.3).

The ribbon of a grid path c0..c(N-1) is made of the edges of its cells. Between consecutive cells
the shared edge is a *portal*; its left and right ends are taken relative to the direction of
travel. The remaining edges of each cell form its left chain (from the left end of its exit
portal, counter-clockwise, to the left end of its entry portal) and its right chain (from the right
end of the entry portal, counter-clockwise, to the right end of the exit portal). The first cell
has no entry portal and the last no exit portal: they use the edge a straight continuation would
cross (the back edge of c0, the far edge of c(N-1)) as a virtual portal, so every cell has chains.

An optional inward safety margin moves every non-portal edge of each cell inward by ``margin``
(metres); portal edges stay in place and so get shorter (by ``2*margin/sqrt(3)`` at each end for
a regular hexagon). Each cell's shrunk region stays convex.

Corner and edge indices follow hexgrid.layout: corner k at 30 + 60k deg, edge d (crossed by a step
in direction d) joins corners d-1 and d, so the polygon is counter-clockwise and vertex k lies
between edges k and k+1.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from hexgrid import Layout, as_cells, direction_between

#: Largest number of chain segments of one cell (a 120 deg turn leaves 4 edges on one side).
MAX_CHAIN_SEGMENTS = 5


class RibbonError(ValueError):
    """The cells do not form a grid path a ribbon can be built from (not adjacent, reversing)."""


@dataclass(frozen=True)
class Corridor:
    """The ribbon of a grid path with N cells (world coordinates, metres).

    ``cells`` (N, 2) axial; ``directions`` (N-1,) step directions; ``turns`` (N-2,) in -2..2;
    ``polygons`` (N, 6, 2) each cell's region after the margin, counter-clockwise;
    ``portals`` (N-1, 2, 2) the shared edge of cells i and i+1 as (left end, right end) after the
    margin; ``left_segments`` / ``right_segments`` (N, MAX_CHAIN_SEGMENTS, 2, 2) each cell's chain
    as segments (a, b) in counter-clockwise order, valid up to ``n_left`` / ``n_right`` (N,) (a
    chain of one point is stored as one zero-length segment); ``start_edge`` and ``end_edge``
    (2, 2) the virtual portals (back edge of c0, far edge of c(N-1)) as (left end, right end) in
    travel direction; ``margin`` the inward margin used.
    """

    layout: Layout
    cells: np.ndarray
    directions: np.ndarray
    turns: np.ndarray
    polygons: np.ndarray
    portals: np.ndarray
    left_segments: np.ndarray
    n_left: np.ndarray
    right_segments: np.ndarray
    n_right: np.ndarray
    start_edge: np.ndarray
    end_edge: np.ndarray
    margin: float

    @property
    def n_cells(self) -> int:
        return int(len(self.cells))

    def left_chain(self) -> np.ndarray:
        """The whole left boundary in travel order as a polyline (M, 2), margin applied."""
        return _chain_polyline(self.left_segments, self.n_left)

    def right_chain(self) -> np.ndarray:
        """The whole right boundary in travel order as a polyline (M, 2), margin applied."""
        return _chain_polyline(self.right_segments, self.n_right, right=True)


def _chain_polyline(segs: np.ndarray, counts: np.ndarray, right: bool = False) -> np.ndarray:
    pts = []
    for i in range(len(counts)):
        s = segs[i, : counts[i]]
        poly = np.concatenate([s[:, 0], s[-1:, 1]], axis=0)
        # left chains run counter-clockwise = against travel; right chains with it
        pts.append(poly if right else poly[::-1])
    return np.concatenate(pts, axis=0)


def step_directions(cells: np.ndarray) -> np.ndarray:
    """Direction index of each step of a grid path (N-1,); raises RibbonError if not adjacent."""
    c = as_cells(cells)
    if len(c) < 2:
        return np.zeros(0, dtype=np.int64)
    try:
        return direction_between(c[:-1], c[1:]).astype(np.int64)
    except ValueError as exc:
        raise RibbonError("consecutive cells of the grid path are not neighbours") from exc


def _offset_vertices(layout: Layout, cells: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Cell polygons (N, 6, 2) with edge k moved inward by offsets[:, k]; vertex k joins edges k, k+1."""
    corners = layout.corners(cells)
    # displacement v of vertex k with n_k . v = -off_k and n_k1 . v = -off_k1
    m_inv = _vertex_shift_matrices(float(layout.rotation))
    rhs = -np.stack([offsets, np.roll(offsets, -1, axis=1)], axis=2)  # (N, 6, 2)
    return corners + np.einsum("nkj,kij->nki", rhs, m_inv)


@functools.lru_cache(maxsize=64)
def _vertex_shift_matrices(rotation: float) -> np.ndarray:
    """(6, 2, 2) inverses of [n_k; n_(k+1)] (outward normals of the edges meeting at vertex k)."""
    ang = rotation + np.radians(60.0 * np.arange(6))
    normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    m = np.stack([normals, np.roll(normals, -1, axis=0)], axis=1)  # (6, 2 rows, 2)
    out = np.linalg.inv(m)
    out.setflags(write=False)
    return out


def build_corridor(layout: Layout, cells: np.ndarray, margin: float = 0.0) -> Corridor:
    """The corridor of a grid path.

    ``cells`` (N, 2) consecutive neighbours (N >= 1), ``margin`` (m, >= 0, < r_c/2) the inward
    safety margin of non-portal edges. Raises RibbonError for non-adjacent cells or a reversing
    step (turn of 180 deg) and ValueError for a bad margin.
    """
    c = as_cells(cells)
    if len(c) < 1:
        raise RibbonError("a grid path needs at least one cell")
    if not (0.0 <= margin < 0.5 * layout.r_c):
        raise ValueError(f"margin must be in [0, r_c/2), got {margin!r}")
    n = len(c)
    dirs = step_directions(c)
    turns = (dirs[1:] - dirs[:-1]) % 6
    turns = np.where(turns > 3, turns - 6, turns)
    if np.any(turns == 3):
        raise RibbonError("the grid path reverses (180 deg turn)")
    # exit edge of each cell (last cell: straight continuation), entry edge (first: back edge)
    if n == 1:
        d_out = np.zeros(1, dtype=np.int64)
        d_in = np.zeros(1, dtype=np.int64)
    else:
        d_out = np.concatenate([dirs, dirs[-1:]])
        d_in = np.concatenate([dirs[:1], dirs])
    e_in = (d_in + 3) % 6
    rows = np.arange(n)
    offsets = np.full((n, 6), float(margin))
    if n > 1:
        offsets[rows[:-1], d_out[:-1]] = 0.0  # real portals are not moved
        offsets[rows[1:], e_in[1:]] = 0.0
    poly = _offset_vertices(layout, c, offsets)

    left_end_out = poly[rows, d_out]  # vertex d_out
    right_end_out = poly[rows, (d_out - 1) % 6]
    left_end_in = poly[rows, (e_in - 1) % 6]
    right_end_in = poly[rows, e_in]

    # chains as vertex runs counter-clockwise
    n_lv = (e_in - 1 - d_out) % 6 + 1  # vertices d_out .. e_in - 1
    n_rv = (d_out - 1 - e_in) % 6 + 1  # vertices e_in .. d_out - 1
    steps = np.arange(MAX_CHAIN_SEGMENTS + 1)
    lv = poly[rows[:, None], (d_out[:, None] + steps[None, :]) % 6]
    rv = poly[rows[:, None], (e_in[:, None] + steps[None, :]) % 6]
    n_left = np.maximum(n_lv - 1, 1)
    n_right = np.maximum(n_rv - 1, 1)
    left_segments = _segments(lv, n_lv)
    right_segments = _segments(rv, n_rv)

    portals = np.stack([left_end_out[:-1], right_end_out[:-1]], axis=1)
    start_edge = np.stack([left_end_in[0], right_end_in[0]])
    end_edge = np.stack([left_end_out[-1], right_end_out[-1]])
    return Corridor(
        layout=layout,
        cells=c.copy(),
        directions=dirs,
        turns=turns.astype(np.int64),
        polygons=poly,
        portals=portals,
        left_segments=left_segments,
        n_left=n_left.astype(np.int64),
        right_segments=right_segments,
        n_right=n_right.astype(np.int64),
        start_edge=start_edge,
        end_edge=end_edge,
        margin=float(margin),
    )


def _segments(verts: np.ndarray, n_verts: np.ndarray) -> np.ndarray:
    """(N, S, 2, 2) segments between consecutive vertices; one-vertex runs become a point segment."""
    seg = np.stack([verts[:, :-1], verts[:, 1:]], axis=2)
    single = n_verts == 1
    seg[single, 0, 1] = seg[single, 0, 0]
    return seg
