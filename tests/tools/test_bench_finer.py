"""tools.bench_finer: the scenarios really have the widths issue 10 names, the OMPL reference tells
drivable from blocked (in the map and inside a grid's free cells), and the largest shipped ratio
solves an L corridor with certified paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexgrid import CellState
from planner import Pose
from planner.derived_model import AUTO_RATIO_LIMIT, auto_model
from tools.bench_finer import (
    FOOTPRINT,
    R_MIN,
    free_cells_region,
    hex_grid,
    l_corridor,
    ompl_drivable,
    parking_lot,
    plan_instance,
)


def _free_run(free: np.ndarray, index: int) -> int:
    """Length (pixels) of the run of True containing ``index`` in a 1-D array."""
    lo = hi = index
    while lo > 0 and free[lo - 1]:
        lo -= 1
    while hi < len(free) - 1 and free[hi + 1]:
        hi += 1
    return hi - lo + 1 if free[index] else 0


def _widths(m, x: float, y: float, axis: int) -> tuple[float, float]:
    """(free width, width left after inflating by the footprint) in metres through (x, y), across
    ``axis`` (0: along x, 1: along y); inflation = centre at least FOOTPRINT from every obstacle
    pixel square (distance to the nearest occupied pixel centre minus half a pixel)."""
    r, c = int(y / m.res), int(x / m.res)
    free = ~m.occ[r, :] if axis == 0 else ~m.occ[:, c]
    clear = (m.dist[r, :] if axis == 0 else m.dist[:, c]) - 0.5 * m.res >= FOOTPRINT
    i = c if axis == 0 else r
    return _free_run(free, i) * m.res, _free_run(clear, i) * m.res


def test_parking_stalls_leave_1_6_m_after_inflation():
    m, pairs = parking_lot(4)
    assert len(pairs) == 4
    for _, goal in pairs:
        free, left = _widths(m, goal.x, goal.y, axis=0)
        assert free == pytest.approx(3.6, abs=1e-9)
        assert left == pytest.approx(1.6, abs=0.11)  # one pixel of rasterisation


def test_l_corridor_is_4_m_wide_with_2_m_left():
    m, ((start, goal),) = l_corridor()
    for x, y, axis in ((start.x + 5.0, start.y, 1), (goal.x, goal.y - 5.0, 0)):
        free, left = _widths(m, x, y, axis)
        assert free == pytest.approx(4.0, abs=1e-9)
        assert left == pytest.approx(2.0, abs=0.11)


def test_ompl_reference_tells_drivable_from_blocked():
    m, ((start, goal),) = l_corridor()
    # the 90 deg corner of the 4 m corridor is just drivable with r = 5 m (0.27 m to spare)
    assert ompl_drivable(m, start, goal, 10.0)
    # facing the wall at the corridor's closed end: no forward way out (2 m free, r = 5 m)
    assert not ompl_drivable(m, Pose(start.x, start.y, math.pi), goal, 1.0)


def test_largest_shipped_ratio_solves_a_wider_l_corridor():
    rho = AUTO_RATIO_LIMIT
    m, ((start, goal),) = l_corridor(width=5.0)
    grid = hex_grid(m, R_MIN / rho, 0.0)
    status, out = plan_instance(grid, m, start, goal, auto_model(rho), 10.0)
    assert status == "OK"  # plan_instance asserts the certificate (1 m clearance included)
    assert out["kappa"] <= 1.0 + 1e-9


def test_free_cells_region_is_the_union_of_free_cells():
    m, _ = l_corridor()
    grid = hex_grid(m, R_MIN / AUTO_RATIO_LIMIT, 0.0)
    inside = free_cells_region(grid)
    free = grid.cells(CellState.FREE)
    blocked = grid.cells(CellState.OCCUPIED)
    centres = grid.layout.cell_to_world(np.concatenate([free[:50], blocked[:50]]))
    assert [inside(x, y) for x, y in centres] == [True] * 50 + [False] * 50
    assert not inside(-100.0, -100.0)  # off the grid


def test_the_4_m_corner_does_not_fit_inside_the_free_cells_at_the_largest_shipped_ratio():
    """Why the 4 m L corridor is unsolved (docs/benchmarks.md): at rho 13 the conservative cells
    leave no room for a forward r = 5 m path round the corner, while they hold one round a 5 m
    corner (the corridor the planner solves; BIT* finds it in 0.3-3.2 s of the 20 s). The finer
    cells that do hold a 4 m path (rho 30) are not asserted: BIT* finds that tight one within 20 s
    in only 4 of 6 tries."""
    m4, ((s4, g4),) = l_corridor()
    m5, ((s5, g5),) = l_corridor(width=5.0)
    rho = AUTO_RATIO_LIMIT
    assert ompl_drivable(m5, s5, g5, 20.0, free_cells_region(hex_grid(m5, R_MIN / rho, 0.0)))
    assert not ompl_drivable(m4, s4, g4, 5.0, free_cells_region(hex_grid(m4, R_MIN / rho, 0.0)))
