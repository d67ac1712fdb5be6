"""Heuristics and the kernel's input tables (planner.heuristics, planner.search_kernel).

The obstacle-aware heuristic is checked against a plain-Python BFS written here, value for value
(the kernel no longer takes the maximum with the euclidean distance, so that maximum must never
bind); consistency is checked on every edge of random maps; the compacted successor tables and
the path's curvature sum are checked against the MotionModel they come from; the bucket open
list's quantum is hand-checked and its search cost compared with the heap's.
"""

from __future__ import annotations

import collections
import math
import importlib
import random

import numpy as np
import pytest

from hexgrid import DIRECTIONS, CellState, HexGrid, Layout
from planner import search
from planner.derived_model import auto_model
from planner.heuristics import euclidean, obstacle_aware
from planner.motion_model import c3_model, pending_curvature, unconstrained_model
from planner.search_kernel import successor_tables
from tests.planner.random_grids import random_grid


def grid_and_goal(rng: random.Random, max_side: int, max_density: float) -> tuple[HexGrid, tuple[int, int] | None]:
    """A random grid of 3..max_side cells a side and a random free goal (None if nothing is free)."""
    grid = random_grid(rng, rng.randint(3, max_side), rng.randint(3, max_side), rng.uniform(0.0, max_density))
    free = grid.cells(CellState.FREE)
    return grid, (tuple(int(v) for v in free[rng.randrange(len(free))]) if len(free) else None)


def python_bfs(grid: HexGrid, goal: tuple[int, int]) -> dict[tuple[int, int], int]:
    """Steps from the goal to every free cell reachable through free cells."""
    free = {(int(q), int(r)) for q, r in grid.cells(CellState.FREE)}
    dist = {goal: 0}
    queue = collections.deque([goal])
    while queue:
        c = queue.popleft()
        for dq, dr in DIRECTIONS:
            n = (c[0] + int(dq), c[1] + int(dr))
            if n in free and n not in dist:
                dist[n] = dist[c] + 1
                queue.append(n)
    return dist


@pytest.mark.parametrize("seed", range(40))
def test_obstacle_aware_is_w_n_times_bfs_and_at_least_euclidean(seed):
    rng = random.Random(seed)
    grid, goal = grid_and_goal(rng, 25, 0.4)
    if goal is None:
        return
    w_n = rng.choice([1.0, 0.7, 3.3, 1e-3])
    oa = obstacle_aware(grid, goal, w_n)
    eu = euclidean(grid, goal, w_n)
    dist = python_bfs(grid, goal)
    flat = grid.flat_index(grid.cells())
    for cell, f in zip(grid.cells(), flat):
        c = (int(cell[0]), int(cell[1]))
        if c in dist:
            assert oa[f] == w_n * float(dist[c]) == max(oa[f], eu[f])  # exact: the maximum never binds
        else:
            assert oa[f] == np.inf
    assert np.all(oa[np.setdiff1d(np.arange(len(oa)), flat)] == np.inf)  # the padding border


def test_float_euclidean_never_exceeds_the_hex_distance():
    # an open grid around the goal: the BFS value is the hex distance, exactly representable; the
    # euclidean value equals it in exact arithmetic along the six axes and must not round above
    r = 150
    grid = HexGrid(Layout(1.0), -r, -r, np.zeros((2 * r + 1, 2 * r + 1), dtype=np.uint8))
    for w_n in (1.0, 0.3):
        oa, eu = obstacle_aware(grid, (0, 0), w_n), euclidean(grid, (0, 0), w_n)
        ok = np.isfinite(eu)
        assert np.all(eu[ok] <= oa[ok])
        for d in DIRECTIONS:  # the axes themselves are where equality holds
            cells = np.arange(1, r + 1)[:, None] * d[None, :]
            cells = cells[grid.in_storage(cells)]
            f = grid.flat_index(cells)
            assert np.all(oa[f] == w_n * np.abs(cells).max(axis=1))


@pytest.mark.parametrize("name", ["euclidean", "obstacle_aware"])
@pytest.mark.parametrize("seed", range(20))
def test_heuristics_are_consistent_and_zero_at_the_goal(name, seed):
    rng = random.Random(100 + seed)
    grid, goal = grid_and_goal(rng, 20, 0.35)
    if goal is None:
        return
    free = grid.cells(CellState.FREE)
    w_n = rng.choice([1.0, 2.5])
    h = (euclidean if name == "euclidean" else obstacle_aware)(grid, goal, w_n)
    assert h[grid.flat_index(np.array([goal]))[0]] == 0.0
    flat = grid.flat_index(free)
    for off in grid.neighbour_offsets():
        a, b = h[flat], h[flat + off]
        both = np.isfinite(a) & np.isfinite(b)
        # every step costs at least w_n; the euclidean bound may round by an ulp
        assert np.all(a[both] <= w_n + b[both] + 1e-12)


@pytest.mark.parametrize("model", [c3_model(), c3_model("ribbon"), unconstrained_model(), auto_model(10.0)],
                         ids=["c3", "c3-ribbon", "unconstrained", "auto10"])  # fmt: skip
def test_successor_tables_list_the_admissible_steps_in_direction_order(model):
    cost = 1.0 + 5.0 * model.step_kappa
    count, direction, state, step_cost = successor_tables(model.next_state, cost)
    for a in range(model.n_states):
        ds = np.flatnonzero(model.next_state[a] >= 0)
        assert count[a] == len(ds)
        assert list(direction[a, : count[a]]) == list(ds)
        assert list(state[a, : count[a]]) == list(model.next_state[a, ds])
        assert list(step_cost[a, : count[a]]) == list(cost[a, ds])


@pytest.mark.parametrize("seed", range(15))
def test_reported_curvature_is_the_model_sum_along_the_path(seed):
    rng = random.Random(200 + seed)
    grid = random_grid(rng, rng.randint(10, 24), rng.randint(10, 24), 0.15)
    free = grid.cells(CellState.FREE)
    if len(free) < 2:
        return
    s, g = (tuple(int(v) for v in free[rng.randrange(len(free))]) for _ in range(2))
    model = rng.choice([c3_model(), auto_model(10.0)])
    sd = rng.choice([None, 0, 4])
    res = search(grid, s, g, model=model, start_direction=sd, w_kappa=3.0)
    if res.path is None:
        return
    a, kappa = model.run(res.path.directions, model.start_state_with_heading(sd))
    assert a >= 0
    assert res.cost_curvature == 3.0 * kappa  # the same additions in the same order
    assert res.cost_cells == float(len(res.path.directions))
    steps = np.diff(res.path.cells, axis=0)
    assert np.array_equal(DIRECTIONS[res.path.directions], steps)


@pytest.mark.parametrize("seed", range(20))
def test_lazy_bfs_gives_the_full_bfs_value_of_every_cell_asked_for(seed):
    from planner.heuristics import begin_heuristic
    from planner.search_kernel import DIST_NONE, DIST_PENDING, bfs_extend, heuristic_value

    rng = random.Random(300 + seed)
    grid, goal = grid_and_goal(rng, 30, 0.4)
    if goal is None:
        return
    w_n = rng.choice([1.0, 0.45])
    full = obstacle_aware(grid, goal, w_n)
    n = len(full)
    free = grid.padded_states() == CellState.FREE
    dist, queue, state = np.empty(n, np.int32), np.empty(n, np.int64), np.empty(2, np.int64)
    euclid = begin_heuristic("obstacle_aware", dist, queue, free, grid, goal, state)
    goal_flat = grid.flat_index(np.array([goal]))[0]
    assert dist[goal_flat] == 0 and np.all(dist[free & (np.arange(n) != goal_flat)] == DIST_PENDING)
    assert np.all(dist[~free] == DIST_NONE)
    offsets = grid.neighbour_offsets()
    for flat in rng.sample(range(n), min(n, 60)):
        steps = dist[flat] if dist[flat] != DIST_PENDING else bfs_extend(dist, queue, offsets, state, flat)
        value = heuristic_value(flat, steps, w_n, euclid) if steps >= 0 else math.inf
        assert value == full[flat]
        done = dist >= 0
        # nothing known so far differs from the full array
        assert np.array_equal(w_n * dist[done].astype(np.float64), full[done])


def test_euclidean_heuristic_value_is_the_filled_one():
    from planner.heuristics import begin_heuristic
    from planner.search_kernel import DIST_NONE, heuristic_value

    rng = random.Random(5)
    grid, goal = grid_and_goal(rng, 20, 0.3)
    full = euclidean(grid, goal, 0.7)
    n = len(full)
    free = grid.padded_states() == CellState.FREE
    dist, state = np.empty(n, np.int32), np.empty(2, np.int64)
    euclid = begin_heuristic("euclidean", dist, np.empty(n, np.int64), free, grid, goal, state)
    assert np.all(dist[~free] == DIST_NONE) and np.all(dist[free] == 0)
    for flat in np.flatnonzero(free):
        assert heuristic_value(flat, 0, 0.7, euclid) == full[flat]


def test_open_list_quantum_hand_checked():
    from planner.search import open_list_quantum

    # c3 curvature_penalty, w_kappa 5: steps cost 1, 1.5, 2, 6; open f span (6 + 1) / 0.5 = 14 levels
    assert open_list_quantum("obstacle_aware", 1.0, np.array([1.0, 1.5, 2.0, 6.0])) == (2.0, 16)
    assert open_list_quantum("obstacle_aware", 1.0, np.array([1.0])) == (1.0, 4)  # unconstrained
    assert open_list_quantum("obstacle_aware", 0.5, np.array([0.5, 0.75])) == (4.0, 8)
    # no power-of-two quantum: 1 + 5 * 0.087, and 0.5 + 12 * 0.1 = 1.7000000000000002
    assert open_list_quantum("obstacle_aware", 1.0, 1.0 + 5.0 * np.array([0.0, 0.087])) == (0.0, 1)
    assert open_list_quantum("obstacle_aware", 0.5, 0.5 + 12.0 * np.array([0.0, 0.1])) == (0.0, 1)
    # euclidean h is no multiple of anything; a ring wider than 4096 slots is not used
    assert open_list_quantum("euclidean", 1.0, np.array([1.0, 2.0])) == (0.0, 1)
    assert open_list_quantum("obstacle_aware", 1.0, np.array([1.0, 1.0 + 2.0**-12])) == (0.0, 1)


@pytest.mark.parametrize("seed", range(6))
def test_bucket_and_heap_open_lists_find_the_same_cost(seed, monkeypatch):
    search_module = importlib.import_module("planner.search")

    rng = random.Random(400 + seed)
    cases = []
    for _ in range(25):
        grid, goal = grid_and_goal(rng, 24, 0.35)
        if goal is None:
            continue
        free = grid.cells(CellState.FREE)
        start = tuple(int(v) for v in free[rng.randrange(len(free))])
        model = rng.choice([c3_model(), unconstrained_model(), auto_model(10.0)])
        sd = rng.choice([None, 2]) if model.tracks_direction else None
        cases.append((grid, start, goal, dict(model=model, start_direction=sd, w_n=rng.choice([1.0, 0.5]),
                                              w_kappa=rng.choice([5.0, 0.0, 2.0]))))  # fmt: skip
    bucket = [search(grid, s, g, **kw) for grid, s, g, kw in cases]
    assert any(search_module.open_list_quantum("obstacle_aware", kw["w_n"], np.array([1.0]))[0] > 0
               for *_, kw in cases)  # fmt: skip
    monkeypatch.setattr(search_module, "open_list_quantum", lambda *args: (0.0, 1))
    heap = [search(grid, s, g, **kw) for grid, s, g, kw in cases]
    for a, b in zip(bucket, heap):
        assert a.status is b.status
        if a.status.value == "ok":
            assert a.cost_total == pytest.approx(b.cost_total, abs=1e-9)


@pytest.mark.parametrize("heuristic", ["obstacle_aware", "euclidean"])  # bucket list, heap
def test_chunked_calls_and_growing_arrays_change_nothing(heuristic, monkeypatch):
    import threading

    search_module = importlib.import_module("planner.search")
    rng = random.Random(77)
    cases = []
    while len(cases) < 6:
        grid = random_grid(rng, 40, 60, 0.2)
        free = grid.cells(CellState.FREE)
        s, g = (tuple(int(v) for v in free[rng.randrange(len(free))]) for _ in range(2))
        cases.append((grid, s, g))
    plain = [search(grid, s, g, heuristic=heuristic) for grid, s, g in cases]
    # a fresh workspace with tiny arrays (grown many times) and a few expansions per kernel call
    monkeypatch.setattr(search_module, "_LOCAL", threading.local())
    monkeypatch.setattr(search_module, "_INITIAL_HEAP", 4)
    monkeypatch.setattr(search_module, "_INITIAL_BLOCKS", 2)
    monkeypatch.setattr(search_module, "_CHUNK", 7)
    small = [search(grid, s, g, heuristic=heuristic) for grid, s, g in cases]
    assert sum(r.expansions for r in plain) > 2000
    for a, b in zip(plain, small):
        assert a.status is b.status and a.expansions == b.expansions
        if a.path is not None:
            assert np.array_equal(a.path.cells, b.path.cells) and a.cost_total == b.cost_total


PENDING_MODELS = {
    "c3": c3_model(),
    "c3 ribbon": c3_model("ribbon"),
    "unconstrained": unconstrained_model(),
    "derived rho 10": auto_model(10.0),
}


def _least_curvature(model, a: int, k: int) -> float:
    """Least summed step_kappa of any k admissible steps from state a, by enumeration (inf: none)."""
    if k == 0:
        return 0.0
    best = math.inf
    for d in range(6):
        b = int(model.next_state[a, d])
        if b >= 0:
            best = min(best, float(model.step_kappa[a, d]) + _least_curvature(model, b, k - 1))
    return best


@pytest.mark.parametrize("name", PENDING_MODELS)
def test_pending_curvature_is_the_least_curvature_of_k_steps(name):
    model = PENDING_MODELS[name]
    table = pending_curvature(model)
    assert np.all(table[0] == 0.0)
    assert np.all(table[1:] >= table[:-1])  # non-decreasing in k: the heuristic's premise
    states = range(model.n_states) if model.n_states <= 80 else random.Random(0).sample(range(model.n_states), 60)
    for a in states:
        for k in range(5):
            want = _least_curvature(model, a, k)
            got = table[min(k, len(table) - 1), a]
            assert got == pytest.approx(want, abs=1e-12) or (math.isinf(want) and math.isinf(got)), (a, k)


def test_pending_curvature_by_hand():
    """c3 with curvature_penalty: straight on costs nothing; from the state after one turn the
    cheapest step is the zig-zag's second window (0, +1, -1), 0.2, or a second turn the same way
    (primitive 8 then 5, 0.1), so one step on costs 0.1 there."""
    model = c3_model()
    table = pending_curvature(model)
    straight = model.start_state_with_heading(0)
    assert table[:, straight].max() == 0.0
    turned, _ = model.run([0, 0, 0, 0, 1], straight)
    assert table[1, turned] == pytest.approx(min(float(k) for k in model.step_kappa[turned][model.next_state[turned] >= 0]))
    assert table[1, turned] > 0


@pytest.mark.parametrize("seed", range(30))
def test_heuristic_with_pending_curvature_is_consistent_on_lifted_states(seed):
    """h(cell, a) = w_n * BFS steps + w_kappa * T[min(steps, K - 1), a] never drops by more than a
    step's cost, and is 0 at the goal: on every admissible step between free cells of random
    maps, for each model."""
    rng = random.Random(seed)
    grid, goal = grid_and_goal(rng, 12, 0.35)
    if goal is None:
        return
    model = list(PENDING_MODELS.values())[seed % len(PENDING_MODELS)]
    w_n, w_kappa = 1.0, rng.choice([0.0, 1.0, 5.0])
    table = pending_curvature(model)
    steps = python_bfs(grid, goal)

    def h(cell, a):
        k = steps[cell]
        t = table[min(k, len(table) - 1), a]
        return w_n * k + (w_kappa * t if math.isfinite(t) else math.inf)

    for a in range(model.n_states):
        assert h(goal, a) == 0.0
    for cell in steps:
        for a in range(model.n_states):
            ha = h(cell, a)
            for d in range(6):
                b = int(model.next_state[a, d])
                nxt = (cell[0] + int(DIRECTIONS[d, 0]), cell[1] + int(DIRECTIONS[d, 1]))
                if b < 0 or nxt not in steps:
                    continue
                cost = w_n + w_kappa * float(model.step_kappa[a, d])
                assert ha <= cost + h(nxt, b) + 1e-12, (cell, a, d)
