"""Random hex grids for the search tests (a stdlib ``random.Random`` drives every draw)."""

from __future__ import annotations

import random

import numpy as np

from hexgrid import CellState, HexGrid, Layout


def random_grid(rng: random.Random, h: int, w: int, density: float, offset: int = 5) -> HexGrid:
    """An h x w grid (r_c 1), each cell occupied with probability ``density``, stored from a
    random (q0, r0) in [-offset, offset]."""
    states = np.array([[CellState.OCCUPIED if rng.random() < density else CellState.FREE for _ in range(w)]
                       for _ in range(h)], dtype=np.uint8)  # fmt: skip
    return HexGrid(Layout(1.0), rng.randint(-offset, offset), rng.randint(-offset, offset), states)
