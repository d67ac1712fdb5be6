"""A* heuristics as one value per padded flat cell (design.md section 4).

Both are admissible and consistent for the cost ``sum(w_n + w_kappa * kappa)``: every step costs at
least ``w_n`` and moves the centre by exactly ``2 r_c``, so a lower bound on the remaining number
of steps, times ``w_n``, changes by at most ``w_n`` per step. These are the per-cell parts; the
search adds to obstacle_aware, per lifted state, the curvature its automaton state must still pay
over that many steps (motion_model.pending_curvature; docs/design-notes.md item 10).
"""

from __future__ import annotations

import numpy as np

from hexgrid import CellState, HexGrid

from .search_kernel import DIST_NONE, bfs_begin, fill_euclidean, fill_obstacle_aware

HEURISTICS: tuple[str, ...] = ("euclidean", "obstacle_aware")


def euclidean(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """The paper's heuristic: ``w_n`` x centre distance to the goal in units of ``2 r_c``.

    Returns float64 (P,) over the padded flat view (P = (height + 2) * (width + 2)), ``inf`` on
    cells that are not free (never entered); the layout's rotation does not change lengths, so
    it is computed in axial units.
    """
    out = np.empty((grid.height + 2) * grid.padded_width, dtype=np.float64)
    free = grid.padded_states() == CellState.FREE
    fill_euclidean(out, free, grid.width, grid.q0, grid.r0, int(goal[0]), int(goal[1]), float(w_n))
    return out


def obstacle_aware(grid: HexGrid, goal: tuple[int, int], w_n: float) -> np.ndarray:
    """``w_n`` x unconstrained hex shortest-path length (steps through free cells) to the goal,
    at least the euclidean value; ``inf`` where the goal cannot be reached at all, which lets the
    search prune those cells. Returns float64 (P,) over the padded flat view."""
    n = (grid.height + 2) * grid.padded_width
    out = np.empty(n, dtype=np.float64)
    free = grid.padded_states() == CellState.FREE
    fill_obstacle_aware(out, np.empty(n, np.int32), np.empty(n, np.int64), free, grid.neighbour_offsets(),
                        int(grid.flat_index(np.array([goal]))[0]), float(w_n))  # fmt: skip
    return out


def begin_heuristic(
    name: str, dist: np.ndarray, queue: np.ndarray, free: np.ndarray, grid: HexGrid, goal: tuple[int, int],
    bfs_state: np.ndarray,
) -> np.ndarray:
    """Prepare the search kernel's heuristic inputs for the named heuristic: ``dist`` (P,) int32
    (search_kernel.DIST_* or a BFS distance), ``queue`` (P,) int64 and ``bfs_state`` (2,) int64
    the lazy BFS's buffers, ``free`` the padded free mask. obstacle_aware begins the BFS from the
    goal (search_kernel.bfs_extend continues it on demand); euclidean marks every free cell 0
    (nothing to compute) and returns the kernel's euclidean parameters, (5,) int64, which are
    empty for obstacle_aware. Raises ValueError for an unknown name."""
    if name == "euclidean":
        np.copyto(dist, np.where(free, 0, DIST_NONE))
        bfs_state[:] = 0  # nothing to continue
        return np.array([grid.padded_width, grid.q0, grid.r0, int(goal[0]), int(goal[1])], dtype=np.int64)
    if name == "obstacle_aware":
        bfs_begin(dist, queue, free, grid.flat_of(goal), bfs_state)
        return np.empty(0, dtype=np.int64)
    raise ValueError(f"unknown heuristic {name!r}; choose one of {', '.join(HEURISTICS)}")
