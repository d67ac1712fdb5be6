"""Oracle: an independent brute-force Dijkstra over the explicit lifted graph (design.md section 4).

Written from the design text only. A lifted state is (cell, the last up to 3 step directions);
a start heading d is the history (d, d, d) (as if three straight steps in d led to the start).
Nothing from planner's tables is reused: the admissibility rule, the primitive classes and
Table II are typed in again here.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from hexgrid import CellState, HexGrid, Layout
from planner import Status, search
from tests.planner.dijkstra import cheapest

AXIAL = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]

# canonical turns (first non-zero turn positive) -> (ribbon, adapted ribbon, curvature penalty)
TABLE = {
    (0, 0, 0): (0.0, 0.0, 0.0),
    (0, 0, 1): (0.087, 0.087, 0.1),
    (0, 1, -1): (0.119, 0.119, 0.2),
    (1, -1, 0): (0.195, 0.119, 0.2),
    (0, 1, 0): (0.429, 0.429, 1.0),
    (1, -1, 1): (0.109, 0.0, 0.0),
    (1, 0, -1): (0.429, 0.429, 1.0),
    (1, 0, 0): (0.507, 0.087, 0.1),
    (1, 0, 1): (0.915, 0.915, 1.0),
}
COLUMN = {"ribbon": 0, "adapted_ribbon": 1, "curvature_penalty": 2}


def signed_turn(d_from, d_to):
    t = (d_to - d_from) % 6
    return t - 6 if t > 3 else t


def turns_ok(turns):
    """Case c3: every turn in {-1, 0, +1}, never two equal non-zero turns in a row."""
    if any(abs(t) > 1 for t in turns):
        return False
    return all(not (a == b != 0) for a, b in zip(turns, turns[1:]))


def window_cost(dirs4, column):
    turns = tuple(signed_turn(a, b) for a, b in zip(dirs4, dirs4[1:]))
    nonzero = [t for t in turns if t]
    if nonzero and nonzero[0] < 0:
        turns = tuple(-t for t in turns)
    return TABLE[turns][column]


def step(history, d, w_n, w_kappa, column):
    """(new history, step cost) or None when the step is not admissible."""
    dirs = (*history, d)
    turns = [signed_turn(a, b) for a, b in zip(dirs, dirs[1:])]
    if not turns_ok(turns):
        return None
    kappa = window_cost(dirs, column) if len(dirs) == 4 else 0.0
    return dirs[-3:], w_n + w_kappa * kappa


def oracle(free, start, goal, start_dir, goal_dir, w_n, w_kappa, column):
    """Minimum cost by Dijkstra over (cell, last <= 3 directions), or None when infeasible."""
    h0 = (start_dir,) * 3 if start_dir is not None else ()

    def steps(state):
        cell, hist = state
        for d, (dq, dr) in enumerate(AXIAL):
            nxt = (cell[0] + dq, cell[1] + dr)
            s = step(hist, d, w_n, w_kappa, column) if nxt in free else None
            if s is not None:
                yield (nxt, s[0]), s[1]

    def is_goal(state):
        cell, hist = state
        return cell == goal and (goal_dir is None or (bool(hist) and hist[-1] == goal_dir))

    return cheapest((start, h0), is_goal, steps)


def check_path(res, free, start, goal, start_dir, goal_dir, w_n, w_kappa, column):
    """Independent check of a returned path; returns its recomputed cost."""
    cells = [tuple(int(v) for v in c) for c in res.path.cells]
    assert cells[0] == start and cells[-1] == goal
    assert all(c in free for c in cells)
    dirs = []
    for a, b in zip(cells, cells[1:]):
        dirs.append(AXIAL.index((b[0] - a[0], b[1] - a[1])))  # raises if not adjacent
    assert list(res.path.directions) == dirs
    full = ([start_dir] * 3 if start_dir is not None else []) + dirs
    if goal_dir is not None:  # the last step (a virtual one for an empty path) goes in goal_dir
        assert full and full[-1] == goal_dir
    turns = [signed_turn(a, b) for a, b in zip(full, full[1:])]
    assert turns_ok(turns)
    cost = w_n * len(dirs)
    for i in range(len(full) - 3):
        if i + 3 >= len(full) - len(dirs):  # windows ending at a real step
            cost += w_kappa * window_cost(full[i : i + 4], column)
    assert res.cost_cells == pytest.approx(w_n * len(dirs), abs=1e-9)
    assert res.cost_total == pytest.approx(res.cost_cells + res.cost_curvature, abs=1e-12)
    return cost


def random_case(rng):
    h, w = rng.randint(8, 12), rng.randint(8, 12)
    density = rng.uniform(0.0, 0.35)
    states = np.zeros((h, w), dtype=np.uint8)
    for r in range(h):
        for q in range(w):
            u = rng.random()
            if u < density:
                states[r, q] = CellState.OCCUPIED if u < 0.8 * density else CellState.UNKNOWN
    grid = HexGrid(Layout(1.0), rng.randint(-3, 3), rng.randint(-3, 3), states)
    cells = [tuple(int(v) for v in c) for c in grid.cells(CellState.FREE)]
    return grid, set(cells), cells


N_MAPS = 300


@pytest.fixture(scope="module")
def cases():
    rng = random.Random(20240601)
    out = []
    while len(out) < N_MAPS:
        grid, free, cells = random_case(rng)
        if len(cells) < 2:
            continue
        start, goal = rng.sample(cells, 2)
        if rng.random() < 0.03:
            goal = start
        params = dict(
            w_n=rng.choice([1.0, 0.5, 2.0]),
            w_kappa=rng.choice([5.0, 0.0, 1.0, 12.0]),
            table=rng.choice(list(COLUMN)),
        )
        headings = (rng.randrange(6), rng.randrange(6))
        expected = {}
        for with_headings in (False, True):
            sd, gd = headings if with_headings else (None, None)
            expected[with_headings] = oracle(
                free, start, goal, sd, gd, params["w_n"], params["w_kappa"], COLUMN[params["table"]]
            )
        out.append((grid, free, start, goal, headings, params, expected))
    return out


@pytest.mark.parametrize("heuristic", ["euclidean", "obstacle_aware"])
def test_astar_matches_brute_force_dijkstra(cases, heuristic):
    feasible = infeasible = 0
    for grid, free, start, goal, headings, p, expected in cases:
        for with_headings in (False, True):
            sd, gd = headings if with_headings else (None, None)
            res = search(
                grid, start, goal, start_direction=sd, goal_direction=gd, cost_table=p["table"],
                w_n=p["w_n"], w_kappa=p["w_kappa"], heuristic=heuristic,
            )  # fmt: skip
            want = expected[with_headings]
            if want is None:
                assert res.status is Status.NO_VALID_PATH, (start, goal, sd, gd, res.message)
                assert res.path is None
                infeasible += 1
                continue
            assert res.status is Status.OK, (start, goal, sd, gd, res.message)
            assert res.cost_total == pytest.approx(want, abs=1e-9)
            recomputed = check_path(res, free, start, goal, sd, gd, p["w_n"], p["w_kappa"], COLUMN[p["table"]])
            assert recomputed == pytest.approx(res.cost_total, abs=1e-9)
            feasible += 1
    # the random set exercises both outcomes substantially
    assert feasible >= 300 and infeasible >= 30
