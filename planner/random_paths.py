"""Random c3-admissible grid paths, for property tests and benchmarks of the smoother.

A path is admissible (design.md section 4, case c3) when every turn is in {-1, 0, +1} and no two
consecutive turns are the same non-zero value; these paths also never visit a cell twice.
"""

from __future__ import annotations

import numpy as np

from hexgrid import DIRECTIONS


def random_admissible_cells(
    rng: np.random.Generator, n_cells: int, *, start_direction: int | None = None, max_restarts: int = 1000
) -> np.ndarray:
    """A uniformly-turning random admissible grid path of ``n_cells`` cells from (0, 0), (n_cells, 2).

    Each step picks a turn uniformly among the admissible ones that do not revisit a cell; a walk
    that gets stuck is restarted (RuntimeError after ``max_restarts``).
    """
    if n_cells < 1:
        raise ValueError("n_cells must be >= 1")
    for _ in range(max_restarts):
        d = int(rng.integers(6)) if start_direction is None else int(start_direction) % 6
        cells = [(0, 0)]
        seen = {(0, 0)}
        last_turn = 0
        q, r = 0, 0
        for i in range(n_cells - 1):
            options = []
            for t in (-1, 0, 1) if i > 0 else (0,):
                if t != 0 and t == last_turn:
                    continue
                nd = (d + t) % 6
                nxt = (q + int(DIRECTIONS[nd, 0]), r + int(DIRECTIONS[nd, 1]))
                if nxt not in seen:
                    options.append((t, nd, nxt))
            if not options:
                break
            t, d, (q, r) = options[int(rng.integers(len(options)))]
            last_turn = t
            cells.append((q, r))
            seen.add((q, r))
        if len(cells) == n_cells:
            return np.array(cells, dtype=np.int64)
    raise RuntimeError(f"no admissible path of {n_cells} cells found in {max_restarts} restarts")
