"""Primitive costs computed with our own ribbon smoother (ribbon-and-primitives.md 3.5, 4.3).

Each of the 9 primitives is smoothed under the paper's ribbon conditions: start at the first
cell's centre heading along the first step, free end (the path ends on entering the last cell;
the smoother's final straight into the goal cell is not counted). The cost is the length-weighted
median of |kappa| along the path times r_min. Expect Table II's rank order, not its values (the
paper's planner is not public; ribbon-and-primitives.md section 5).
"""

from __future__ import annotations

import functools

import numpy as np

from hexgrid import DIRECTIONS, Layout

from .primitives import PRIMITIVES
from .smoothing import smooth, weighted_median_abs_kappa

#: The paper's upper bound of case c3 (r_min / r_c; r_c is the apothem in hexpath).
C3_RATIO = 3.329


def primitive_cells(turns: tuple[int, ...], start_direction: int = 0) -> np.ndarray:
    """The 5 cells (5, 2) of a primitive from (0, 0), first step in ``start_direction``."""
    d = start_direction % 6
    cells = [np.zeros(2, dtype=np.int64), DIRECTIONS[d].copy()]
    for t in turns:
        d = (d + int(t)) % 6
        cells.append(cells[-1] + DIRECTIONS[d])
    return np.array(cells, dtype=np.int64)


@functools.lru_cache(maxsize=16)
def _computed(ratio: float) -> tuple[float, ...]:
    layout = Layout(1.0)
    r_min = ratio * layout.r_c
    out = []
    for p in PRIMITIVES:
        res = smooth(layout, primitive_cells(p.turns), r_min)
        if not res.ok:
            raise RuntimeError(f"primitive {p.id} {p.turns} cannot be smoothed at r_min/r_c = {ratio}: {res.reason}")
        out.append(weighted_median_abs_kappa(res.path.arcs[:-1]) * r_min)
    return tuple(out)


def compute_primitive_costs(ratio: float = C3_RATIO) -> dict[int, float]:
    """Median curvature x r_min of each primitive ID 1..9 smoothed at r_min = ratio * r_c.

    Raises RuntimeError when a primitive cannot be smoothed (ratio above the c3 bound) and
    ValueError for a non-positive ratio.
    """
    if not ratio > 0:
        raise ValueError(f"ratio must be positive, got {ratio!r}")
    return {p.id: c for p, c in zip(PRIMITIVES, _computed(float(ratio)))}


def computed_cost_table() -> dict[int, float]:
    """The ``cost_table = "computed"`` mapping used by the search (at the c3 ratio)."""
    return compute_primitive_costs(C3_RATIO)


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of two equally long sequences (average ranks for ties)."""
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def format_comparison_table(ratio: float = C3_RATIO) -> str:
    """The primitive table with a ``computed`` column next to Table II, and the rank agreement
    (Spearman) of the computed costs with the paper's Ribbon column."""
    from .primitives import format_primitive_table

    costs = compute_primitive_costs(ratio)
    values = [costs[p.id] for p in PRIMITIVES]
    rho = spearman(np.array(values), np.array([p.ribbon for p in PRIMITIVES]))
    return (
        format_primitive_table({"computed": values})
        + f"computed: median |kappa| x r_min of our ribbon smoother at r_min/r_c = {ratio:g} "
        f"(r_c = apothem); Spearman vs Ribbon = {rho:.2f}\n"
    )
