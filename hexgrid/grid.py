"""HexGrid: a dense axial region of cells with per-cell state.

Storage is the axial parallelogram ``q0 <= q < q0 + width``, ``r0 <= r < r0 + height`` (row = r - r0,
column = q - q0); the wasted corners of the parallelogram are accepted. Kernels get a padded copy
with a one-cell border of OUTSIDE cells, so every neighbour of a stored cell is a valid flat
index: ``flat = (row + 1) * (width + 2) + (col + 1)`` and neighbour d is ``flat + offsets[d]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .errors import InvalidGrid
from .layout import DIRECTIONS, CellLike, Layout, as_cells


class CellState(IntEnum):
    """Per-cell state; only FREE cells are traversable."""

    FREE = 0
    OCCUPIED = 1
    UNKNOWN = 2
    OUTSIDE = 3  # not part of the map (the padding border, or no map data under the cell)


@dataclass(frozen=True)
class HexGrid:
    """A region of hex cells with states (uint8 CellState codes, shape (height, width))."""

    layout: Layout
    q0: int
    r0: int
    states: np.ndarray

    def __post_init__(self) -> None:
        s = np.asarray(self.states)
        if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 1:
            raise InvalidGrid(f"states must be a non-empty 2-D array, got shape {s.shape}")
        if s.dtype != np.uint8:
            if not np.issubdtype(s.dtype, np.integer):
                raise InvalidGrid(f"states must be integer CellState codes, got {s.dtype}")
            s = s.astype(np.uint8)
        if s.size and s.max() > CellState.OUTSIDE:
            raise InvalidGrid("states contain values that are not CellState codes")
        s = np.array(s, dtype=np.uint8, copy=True)
        s.setflags(write=False)
        object.__setattr__(self, "states", s)
        object.__setattr__(self, "q0", int(self.q0))
        object.__setattr__(self, "r0", int(self.r0))

    @property
    def height(self) -> int:
        return int(self.states.shape[0])

    @property
    def width(self) -> int:
        return int(self.states.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    def with_states(self, states: np.ndarray) -> "HexGrid":
        """The same region and layout with other states."""
        return HexGrid(self.layout, self.q0, self.r0, states)

    # --- cells ----------------------------------------------------------------------------------

    def in_storage(self, cells: CellLike) -> np.ndarray:
        c = as_cells(cells)
        col = c[:, 0] - self.q0
        row = c[:, 1] - self.r0
        return (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)

    def state(self, cells: CellLike) -> np.ndarray:
        """CellState code of each cell; OUTSIDE for cells beyond the stored region."""
        c = as_cells(cells)
        inside = self.in_storage(c)
        out = np.full(len(c), CellState.OUTSIDE, dtype=np.uint8)
        out[inside] = self.states[c[inside, 1] - self.r0, c[inside, 0] - self.q0]
        return out

    def contains(self, cells: CellLike) -> np.ndarray:
        """True for cells that are part of the map (stored and not OUTSIDE)."""
        return self.state(cells) != CellState.OUTSIDE

    def is_free(self, cells: CellLike) -> np.ndarray:
        return self.state(cells) == CellState.FREE

    def cells(self, state: CellState | None = None) -> np.ndarray:
        """All stored cells (N, 2), row-major, optionally only those with the given state."""
        rows, cols = np.nonzero(np.ones(self.shape, bool) if state is None else self.states == state)
        return np.stack([cols + self.q0, rows + self.r0], axis=1).astype(np.int64)

    def world_to_cell(self, points: np.ndarray) -> np.ndarray:
        return self.layout.world_to_cell(points)

    def cell_to_world(self, cells: CellLike) -> np.ndarray:
        return self.layout.cell_to_world(cells)

    # --- flat padded view for kernels -----------------------------------------------------------

    @property
    def padded_width(self) -> int:
        return self.width + 2

    def padded_states(self) -> np.ndarray:
        """States with a one-cell OUTSIDE border, flattened (length (height+2)*(width+2))."""
        p = np.full((self.height + 2, self.width + 2), CellState.OUTSIDE, dtype=np.uint8)
        p[1:-1, 1:-1] = self.states
        return p.ravel()

    def neighbour_offsets(self) -> np.ndarray:
        """Flat-index offset of neighbour direction 0..5 in the padded view, int64 (6,)."""
        return (DIRECTIONS[:, 1] * self.padded_width + DIRECTIONS[:, 0]).astype(np.int64)

    def flat_index(self, cells: CellLike) -> np.ndarray:
        """Padded flat index of stored cells; raises ValueError for cells outside storage."""
        c = as_cells(cells)
        if not np.all(self.in_storage(c)):
            raise ValueError("cell outside the grid's stored region")
        return (c[:, 1] - self.r0 + 1) * self.padded_width + (c[:, 0] - self.q0 + 1)

    def flat_of(self, cell: tuple[int, int]) -> int:
        """:meth:`flat_index` of one stored (q, r) cell, without arrays (per-query hot paths); the
        caller has checked that the cell is stored."""
        return (int(cell[1]) - self.r0 + 1) * self.padded_width + (int(cell[0]) - self.q0 + 1)

    def cell_of_flat(self, flat: np.ndarray | int) -> np.ndarray:
        """Inverse of :meth:`flat_index`, shape (N, 2)."""
        f = np.atleast_1d(np.asarray(flat, dtype=np.int64))
        out = np.empty((len(f), 2), dtype=np.int64)
        row, col = np.divmod(f, self.padded_width)
        out[:, 0] = col + (self.q0 - 1)
        out[:, 1] = row + (self.r0 - 1)
        return out
