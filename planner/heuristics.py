"""A* heuristics as one value per padded flat cell (design.md section 4).

Both are admissible and consistent for the cost ``sum(w_n + w_kappa * kappa)``: every step costs at
least ``w_n`` and moves the centre by exactly ``2 r_c``, so a lower bound on the remaining number
of steps, times ``w_n``, changes by at most ``w_n`` per step.
"""

from __future__ import annotations

import numpy as np

from hexgrid import CellState, HexGrid

from .search_kernel import bfs_begin, fill_euclidean, fill_obstacle_aware

HEURISTICS: tuple[str, ...] = ("euclidean", "obstacle_aware")


def euclidean(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """The paper's heuristic: ``w_n`` x centre distance to the goal in units of ``2 r_c``.

    Returns float64 (P,) over the padded flat view (P = (height + 2) * (width + 2)), ``inf`` on
    cells that are not free (never entered); the layout's rotation does not change lengths, so
    it is computed in axial units.
    """
    out = np.empty((grid.height + 2) * grid.padded_width, dtype=np.float64)
    fill_heuristic("euclidean", out, np.empty(0, np.int64), np.empty(0, np.bool_), None, grid, goal, w_n)
    return out


def obstacle_aware(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """``w_n`` x unconstrained hex shortest-path length (steps through free cells) to the goal,
    at least the euclidean value; ``inf`` where the goal cannot be reached at all, which lets the
    search prune those cells. Returns float64 (P,) over the padded flat view."""
    n = (grid.height + 2) * grid.padded_width
    out = np.empty(n, dtype=np.float64)
    fill_heuristic("obstacle_aware", out, np.empty(n, np.int64), np.empty(n, np.bool_), None, grid, goal, w_n)
    return out


def fill_heuristic(
    name: str,
    out: np.ndarray,
    queue: np.ndarray,
    todo: np.ndarray,
    free: np.ndarray | None,
    grid: HexGrid,
    goal: tuple[int, int],
    w_n: float,
    bfs_state: np.ndarray | None = None,
) -> None:
    """Write the named heuristic into ``out`` (P,) float64, reusing caller buffers: ``queue`` (P,)
    int64 and ``todo`` (P,) bool scratch (obstacle_aware only), ``free`` the padded free mask
    (computed when None). With ``bfs_state`` ((4,) int64) obstacle_aware is only begun: ``out``
    is NaN on free cells the BFS has not reached, and search_kernel.bfs_extend(out, queue, todo,
    offsets, bfs_state, w_n, cell) continues it on demand (the search's kernel does).
    Raises ValueError for an unknown name."""
    gq, gr = int(goal[0]), int(goal[1])
    if free is None:
        free = grid.padded_states() == CellState.FREE
    if name == "euclidean":
        fill_euclidean(out, free, grid.width, grid.q0, grid.r0, gq, gr, float(w_n))
        if bfs_state is not None:
            bfs_state[:] = 0  # nothing to continue
    elif name == "obstacle_aware":
        goal_flat = (gr - grid.r0 + 1) * grid.padded_width + (gq - grid.q0 + 1)  # grid.flat_index
        if bfs_state is None:
            fill_obstacle_aware(out, queue, todo, free, grid.neighbour_offsets(), goal_flat, float(w_n))
        else:
            bfs_begin(out, queue, todo, free, goal_flat, bfs_state)
    else:
        raise ValueError(f"unknown heuristic {name!r}; choose one of {', '.join(HEURISTICS)}")
