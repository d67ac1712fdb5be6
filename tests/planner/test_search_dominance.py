"""Dominance pruning: planner.motion_model.dominance_margins and its use in planner.search.

``D[b, a]`` must bound, over every continuation admissible from state a, how much more curvature
it costs from state b, and must be inf when such a continuation is not admissible from b or ends
with another last direction. That is checked by brute force over all continuations of up to a
few steps (for c3, whose states forget everything after three steps, the bound is also attained,
so the table is exact). The pruned search is compared with a plain Dijkstra over the model's own
lifted graph, written here (c3 with each cost table, unconstrained, a derived model, random
headings, forbidden windows), and must return the same cost; pruning must actually prune.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import DIRECTIONS, CellState, HexGrid, Layout
from planner import Status, search
from planner.derived_model import auto_model
from planner.motion_model import MotionModel, c3_model, dominance_margins, unconstrained_model
from tests.planner.dijkstra import cheapest
from tests.planner.random_grids import random_grid

AXIAL = [tuple(int(v) for v in d) for d in DIRECTIONS]


def continuations(model: MotionModel, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Every step sequence of 0..max_steps steps from every state: summed step_kappa (A, S)
    (nan where the sequence is not admissible from that state) and the last direction of the
    state it ends in (A, S) (-9 where not admissible)."""
    ns, sk, ld = model.next_state, model.step_kappa, model.last_direction
    n = model.n_states
    state = np.arange(n)[:, None]
    cost = np.zeros((n, 1))
    costs, lasts = [cost], [ld[state]]
    for _ in range(max_steps):
        ok = state >= 0
        nxt = np.where(ok[:, :, None], ns[np.maximum(state, 0)], -1)  # (A, S, 6)
        add = np.where(ok[:, :, None], sk[np.maximum(state, 0)], 0.0)
        state = nxt.reshape(n, -1)
        cost = (cost[:, :, None] + add).reshape(n, -1)
        cost = np.where(state >= 0, cost, np.nan)
        costs.append(cost)
        lasts.append(np.where(state >= 0, ld[np.maximum(state, 0)], -9))
    return np.concatenate(costs, axis=1), np.concatenate(lasts, axis=1)


def check_bound(model: MotionModel, margins: np.ndarray, max_steps: int, exact: bool) -> None:
    cost, last = continuations(model, max_steps)
    for a in range(model.n_states):
        mine = np.isfinite(cost[a])  # the continuations admissible from a
        other_ok = np.isfinite(cost[:, mine]) & (last[:, mine] == last[a, mine])
        diff = np.where(other_ok, cost[:, mine] - cost[a, mine], np.inf)
        worst = diff.max(axis=1)  # (A,) the dearest continuation from each b, inf if one fails
        finite = np.isfinite(margins[:, a])
        # an upper bound: a finite margin covers every continuation, and nothing fails there
        assert np.all(worst[finite] <= margins[finite, a] + 1e-12), a
        if exact:
            np.testing.assert_allclose(worst[finite], margins[finite, a], atol=1e-12)
            assert np.all(np.isinf(worst[~finite])), a


@pytest.mark.parametrize("table", ["curvature_penalty", "ribbon", "adapted_ribbon"])
def test_c3_margins_are_exact(table):
    model = c3_model(table)
    margins = dominance_margins(model)
    assert np.all(np.diag(margins) == 0.0)
    check_bound(model, margins, 4, exact=True)
    # some states do dominate others (else pruning would be pointless), only with the same last
    # direction
    off = np.isfinite(margins) & ~np.eye(model.n_states, dtype=bool)
    assert off.sum() > model.n_states
    b, a = np.nonzero(off)
    assert np.all(model.last_direction[b] == model.last_direction[a])


def test_hand_checked_c3_margins():
    model = c3_model("curvature_penalty")
    index = {label: k for k, label in enumerate(model.labels)}
    straight, left = index[(0, (0, 0))], index[(0, (0, 1))]  # last turns (0, 0) and (0, +1)
    margins = dominance_margins(model)
    # a left turn next is admissible after (0, 0) but not after (0, +1)
    assert math.isinf(margins[left, straight])
    # from (0, +1) the next turns t1 t2 are any admissible pair with t1 != +1; the windows then
    # differ in their oldest turn only for two steps. Table II (curvature_penalty):
    #   t1 = 0:  k(0,0,0) - k(0,1,0) = -1.0, then at best k(0,0,0) - k(1,0,0) = -0.1
    #   t1 = -1: k(0,0,-1) - k(0,1,-1) = 0.1 - 0.2 = -0.1, then t2 = 0: k(0,-1,0) - k(1,-1,0)
    #            = 1.0 - 0.2 = +0.8 (t2 = +1: 0.2 - 0.0)
    # so the straight history is at most 0.7 dearer on any continuation
    assert margins[straight, left] == pytest.approx(0.7, abs=1e-12)


def test_unconstrained_and_derived_margins_are_upper_bounds():
    one = unconstrained_model()
    assert dominance_margins(one).tolist() == [[0.0]]
    derived = auto_model(10.0)
    margins = dominance_margins(derived)
    assert np.isfinite(margins).sum() > derived.n_states  # it prunes something
    check_bound(derived, margins, 3, exact=False)


def random_model(rng: np.random.Generator, n: int) -> MotionModel:
    """A random automaton: any transitions (-1 = inadmissible), costs from a few values."""
    nxt = rng.integers(-1, n, size=(n, 6)).astype(np.int32)
    kappa = rng.choice([0.0, 0.1, 0.25, 1.0], size=(n, 6))
    last = rng.integers(-1, 3, size=n).astype(np.int32)
    return MotionModel(
        name="random", next_state=nxt, step_kappa=kappa, last_direction=last, initial_state=0,
        heading_states=rng.integers(0, n, size=6), history_cells=2,
        labels=tuple((int(d), (k,)) for k, d in enumerate(last)),
    )  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6))
def test_random_automata_margins_are_upper_bounds(seed, n):
    model = random_model(np.random.default_rng(seed), n)
    margins = dominance_margins(model)
    assert np.all(np.diag(margins) == 0.0)
    check_bound(model, margins, 6, exact=False)


def test_unconverged_margins_fall_back_to_no_pruning():
    # one round cannot reach the fixpoint of the c3 table, so the result must be all inf
    model = c3_model()
    margins = dominance_margins(model, max_rounds=1)
    assert np.all(np.isinf(margins[~np.eye(model.n_states, dtype=bool)]))
    assert np.all(np.diag(margins) == 0.0)


# --- the pruned search against a Dijkstra over the model's lifted graph ----------------------------


def model_dijkstra(free, model, start, goal, sd, gd, w_n, w_kappa, forbidden=frozenset()):
    """Minimum cost over lifted states (cell, a) using the model's tables, or None."""

    def steps(state):
        cell, a = state
        for d, (dq, dr) in enumerate(AXIAL):
            a2 = int(model.next_state[a, d])
            nxt = (cell[0] + dq, cell[1] + dr)
            if a2 >= 0 and nxt in free and (nxt, a2) not in forbidden:
                yield (nxt, a2), w_n + w_kappa * float(model.step_kappa[a, d])

    def is_goal(state):
        return state[0] == goal and (gd is None or model.last_direction[state[1]] == gd)

    return cheapest((start, model.start_state_with_heading(sd)), is_goal, steps)


def random_map(rng: random.Random, lo: int, hi: int):
    h, w = rng.randint(lo, hi), rng.randint(lo, hi)
    grid = random_grid(rng, h, w, rng.uniform(0.0, 0.3), offset=3)
    cells = [tuple(int(v) for v in c) for c in grid.cells(CellState.FREE)]
    return grid, set(cells), cells


MODELS = {
    "c3": (c3_model(), 120, (8, 11)),
    "c3_ribbon": (c3_model("ribbon"), 60, (8, 11)),
    "unconstrained": (unconstrained_model(), 40, (8, 11)),
    "derived": (auto_model(10.0), 20, (5, 7)),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_pruned_search_matches_model_dijkstra(name):
    model, n_maps, (lo, hi) = MODELS[name]
    rng = random.Random(sorted(MODELS).index(name) + 7)
    feasible = 0
    for _ in range(n_maps):
        grid, free, cells = random_map(rng, lo, hi)
        if len(cells) < 2:
            continue
        start, goal = rng.sample(cells, 2)
        w_n, w_kappa = rng.choice([1.0, 0.5]), rng.choice([5.0, 0.0, 12.0])
        headings = [(None, None)]
        if model.tracks_direction:
            headings.append((rng.randrange(6), rng.randrange(6)))
        for sd, gd in headings:
            want = model_dijkstra(free, model, start, goal, sd, gd, w_n, w_kappa)
            res = search(grid, start, goal, start_direction=sd, goal_direction=gd, model=model, w_n=w_n,
                         w_kappa=w_kappa)  # fmt: skip
            if want is None:
                assert res.status is Status.NO_VALID_PATH, res.message
                continue
            assert res.status is Status.OK, res.message
            assert res.cost_total == pytest.approx(want, abs=1e-9)
            again = search(grid, start, goal, start_direction=sd, goal_direction=gd, model=model, w_n=w_n,
                           w_kappa=w_kappa)  # fmt: skip
            assert np.array_equal(again.path.cells, res.path.cells)  # deterministic
            feasible += 1
    assert feasible >= n_maps // 3


def test_forbidden_windows_search_exactly():
    # with forbidden lifted states pruning is off; the result must still be the optimum
    model = c3_model()
    rng = random.Random(11)
    checked = 0
    for _ in range(60):
        grid, free, cells = random_map(rng, 8, 10)
        if len(cells) < 2:
            continue
        start, goal = rng.sample(cells, 2)
        plain = search(grid, start, goal)
        if plain.status is not Status.OK or len(plain.path.cells) < 6:
            continue
        k = rng.randrange(len(plain.path.cells) - 4)
        window = [tuple(int(v) for v in c) for c in plain.path.cells[k : k + 4]]
        dirs = [AXIAL.index((b[0] - a[0], b[1] - a[1])) for a, b in zip(window, window[1:])]
        states = set(range(model.n_states))
        for d in dirs:  # every state a path can be in after the window
            states = {int(model.next_state[s, d]) for s in states} - {-1}
        banned = frozenset((window[-1], s) for s in states)
        want = model_dijkstra(free, model, start, goal, None, None, 1.0, 5.0, banned)
        res = search(grid, start, goal, forbidden=[window])
        if want is None:
            assert res.status is Status.NO_VALID_PATH
        else:
            assert res.status is Status.OK and res.cost_total == pytest.approx(want, abs=1e-9)
        checked += 1
    assert checked >= 20


def test_pruning_prunes():
    # a forbidden window in a walled-off pocket changes no path but turns pruning off
    rng = np.random.default_rng(3)
    totals = np.zeros(2)
    for _ in range(4):
        states = (rng.random((30, 40)) < 0.2).astype(np.uint8) * CellState.OCCUPIED
        states[0, 0] = states[12, 30] = CellState.FREE
        states[25:30, 34:40] = CellState.OCCUPIED
        states[27, 36:40] = CellState.FREE
        grid = HexGrid(Layout(1.0), 0, 0, states)
        pocket = [(36, 27), (37, 27), (38, 27), (39, 27)]
        pruned = search(grid, (0, 0), (30, 12), start_direction=1)
        unpruned = search(grid, (0, 0), (30, 12), start_direction=1, forbidden=[pocket])
        assert pruned.status is unpruned.status
        if pruned.status is Status.OK:
            assert pruned.cost_total == pytest.approx(unpruned.cost_total, abs=1e-9)
        totals += (pruned.expansions, unpruned.expansions)
    assert totals[0] < 0.95 * totals[1], totals
