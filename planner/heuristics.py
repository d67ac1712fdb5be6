"""A* heuristics as one value per padded flat cell (design.md section 4).

Both are admissible and consistent for the cost ``sum(w_n + w_kappa * kappa)``: every step costs at
least ``w_n`` and moves the centre by exactly ``2 r_c``, so a lower bound on the remaining number
of steps, times ``w_n``, changes by at most ``w_n`` per step.
"""

from __future__ import annotations

import math

import numpy as np

from hexgrid import CellState, HexGrid

from .search_kernel import bfs_steps

HEURISTICS: tuple[str, ...] = ("euclidean", "obstacle_aware")


def _padded_axial(grid: HexGrid) -> tuple[np.ndarray, np.ndarray]:
    """Axial (q, r) of every padded flat cell, each (P,) int64."""
    rows, cols = np.divmod(np.arange((grid.height + 2) * grid.padded_width, dtype=np.int64), grid.padded_width)
    return cols - 1 + grid.q0, rows - 1 + grid.r0


def euclidean(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """The paper's heuristic: ``w_n`` x centre distance to the goal in units of ``2 r_c``.

    Returns float64 (P,) over the padded flat view (P = (height + 2) * (width + 2)).
    """
    q, r = _padded_axial(grid)
    dq = (q - goal[0]).astype(np.float64)
    dr = (r - goal[1]).astype(np.float64)
    # centre offset / (2 r_c) = (dq + dr / 2, sqrt(3) / 2 * dr); rotation does not change lengths
    return w_n * np.hypot(dq + 0.5 * dr, (math.sqrt(3.0) / 2.0) * dr)


def obstacle_aware(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """``w_n`` x unconstrained hex shortest-path length (steps through free cells) to the goal,
    at least the euclidean value; ``inf`` where the goal cannot be reached at all, which lets the
    search prune those cells. Returns float64 (P,) over the padded flat view."""
    free = grid.padded_states() == CellState.FREE
    goal_flat = int(grid.flat_index(goal)[0])
    steps = bfs_steps(free, grid.neighbour_offsets(), goal_flat)
    h = np.maximum(w_n * steps.astype(np.float64), euclidean(grid, goal, w_n))
    h[steps < 0] = np.inf
    return h


def heuristic_values(name: str, grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """The named heuristic's per-cell values; raises ValueError for an unknown name."""
    if name == "euclidean":
        return euclidean(grid, goal, w_n)
    if name == "obstacle_aware":
        return obstacle_aware(grid, goal, w_n)
    raise ValueError(f"unknown heuristic {name!r}; choose one of {', '.join(HEURISTICS)}")
