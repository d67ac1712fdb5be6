"""The turn-history automaton tables (planner.motion_model)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import MotionModel, c3_model, cost_table, unconstrained_model
from planner.errors import InvalidCostTable, InvalidMotionModel
from planner.motion_model import window_model
from planner.primitives import is_admissible, primitive_id


def turns_of(directions):
    t = [((b - a) % 6) for a, b in zip(directions, directions[1:])]
    return [v - 6 if v > 3 else v for v in t]


def test_c3_state_count_and_labels():
    m = c3_model()
    # no history (1) + one step (6) + two steps (6 x 3 turns) + full (6 x 7 admissible pairs)
    assert m.n_states == 1 + 6 + 18 + 42
    assert m.history_cells == 4
    assert m.labels[m.initial_state] == (-1, ())
    assert m.last_direction[m.initial_state] == -1
    assert m.next_state.dtype == np.int32 and m.step_kappa.dtype == np.float64
    assert m.tracks_direction
    for d in range(6):
        assert m.labels[m.start_state_with_heading(d)] == (d, (0, 0))
    assert m.start_state_with_heading(None) == m.initial_state
    with pytest.raises(ValueError):
        m.start_state_with_heading(6)


def test_c3_transitions_follow_labels():
    m = c3_model("ribbon")
    table = cost_table("ribbon")
    for a, (last, turns) in enumerate(m.labels):
        assert m.last_direction[a] == last
        for d in range(6):
            nxt = m.next_state[a, d]
            if last < 0:
                assert m.labels[nxt] == (d, ()) and m.step_kappa[a, d] == 0
                continue
            t = turns_of([last, d])[0]
            window = (*turns, t)
            if not is_admissible(window):
                assert nxt == -1
                continue
            assert m.labels[nxt] == (d, window[-2:])
            expected = table[primitive_id(window)] if len(window) == 3 else 0.0
            assert m.step_kappa[a, d] == expected


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 5), min_size=0, max_size=12), st.sampled_from(["ribbon", "adapted_ribbon", "curvature_penalty"]))
def test_run_accepts_exactly_admissible_sequences(directions, name):
    m = c3_model(name)
    table = cost_table(name)
    a, kappa = m.run(directions)
    turns = turns_of(directions)
    assert (a >= 0) == is_admissible(turns)
    if a >= 0:
        expected = sum(table[primitive_id(turns[i : i + 3])] for i in range(len(turns) - 2))
        assert kappa == pytest.approx(expected, abs=1e-12)
        if directions:
            assert m.last_direction[a] == directions[-1]


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 5), st.lists(st.integers(0, 5), min_size=1, max_size=8))
def test_heading_start_is_a_virtual_straight_history(d0, directions):
    m = c3_model()
    a1, k1 = m.run(directions, m.start_state_with_heading(d0))
    a2, k2 = m.run([d0, d0, d0, *directions])
    assert a1 == a2
    if a1 >= 0:
        assert k1 == pytest.approx(k2, abs=1e-12)


def test_c3_accepts_arrays_and_mappings():
    arr = cost_table("adapted_ribbon")
    assert np.array_equal(c3_model(arr).step_kappa, c3_model("adapted_ribbon").step_kappa)
    m = c3_model({i: 2.0 for i in range(1, 10)})
    assert set(np.unique(m.step_kappa)) == {0.0, 2.0}
    with pytest.raises(InvalidCostTable):
        c3_model("nope")
    with pytest.raises(InvalidMotionModel):
        c3_model(np.zeros(9))


def test_unconstrained_model():
    m = unconstrained_model()
    assert m.n_states == 1 and m.history_cells == 1
    assert np.all(m.next_state == 0) and np.all(m.step_kappa == 0)
    assert m.last_direction.tolist() == [-1]
    assert not m.tracks_direction
    assert m.start_state_with_heading(3) == 0
    assert m.run([0, 3, 0, 3]) == (0, 0.0)


def test_generic_window_model_with_six_cell_windows():
    # a derived n = 6 rule: c3 plus "at most two non-zero turns per 4-turn window"
    def admissible(w):
        return is_admissible(w) and sum(1 for t in w if t) <= 2

    m = window_model("n6", 4, admissible, lambda w: float(sum(abs(t) for t in w)))
    assert m.history_cells == 5
    assert m.labels[m.start_state_with_heading(2)] == (2, (0, 0, 0))
    assert m.run([0, 1, 0, 1])[0] == -1
    a, k = m.run([0, 0, 0, 1])
    assert a >= 0 and k == 0.0  # 5 cells: shorter than a 6-cell window, no cost yet
    a, k = m.run([0, 0, 0, 0, 1])
    assert a >= 0 and k == 1.0  # the first 6-cell window (0, 0, 0, 1)


def test_motion_model_validates_tables():
    good = unconstrained_model()
    with pytest.raises(InvalidMotionModel, match="shape"):
        MotionModel("x", np.zeros((1, 5)), np.zeros((1, 5)), [-1], 0, np.zeros(6), 1, ((-1, ()),))
    with pytest.raises(InvalidMotionModel, match="state index"):
        MotionModel("x", np.full((1, 6), 3), good.step_kappa, [-1], 0, np.zeros(6), 1, ((-1, ()),))
    with pytest.raises(InvalidMotionModel, match="finite"):
        MotionModel("x", good.next_state, -np.ones((1, 6)), [-1], 0, np.zeros(6), 1, ((-1, ()),))
    with pytest.raises(InvalidMotionModel, match="history_cells"):
        MotionModel("x", good.next_state, good.step_kappa, [-1], 0, np.zeros(6), 0, ((-1, ()),))
    assert not good.next_state.flags.writeable


def test_minimise_merges_only_equivalent_states():
    from planner.motion_model import minimise

    assert minimise(c3_model("ribbon")).n_states == 67  # every state matters with ribbon costs
    small = minimise(c3_model("curvature_penalty"))
    # (d, +1, 0) and (d, -1, 0) have the same future under curvature_penalty (8 = 8, 9 = 7 = 1.0)
    assert small.n_states == 67 - 6
    assert minimise(small).n_states == small.n_states
    rng = np.random.default_rng(3)
    full = c3_model("curvature_penalty")
    for _ in range(300):
        dirs = rng.integers(0, 6, size=rng.integers(0, 10)).tolist()
        d0 = int(rng.integers(0, 6))
        for start in (None, d0):
            a, k = full.run(dirs, full.start_state_with_heading(start))
            b, k2 = small.run(dirs, small.start_state_with_heading(start))
            assert (a >= 0) == (b >= 0)
            if a >= 0:
                assert k == k2 and full.last_direction[a] == small.last_direction[b]
