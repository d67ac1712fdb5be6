"""HexGrid: storage conventions, padded flat view and neighbour offsets, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import CellState, Hex, HexGrid, InvalidGrid, Layout, neighbours

FREE, OCC, UNK, OUT = (int(s) for s in CellState)


def _grid() -> HexGrid:
    states = np.array([[FREE, OCC, FREE], [UNK, FREE, OUT]], dtype=np.uint8)
    return HexGrid(Layout(1.0), q0=-1, r0=2, states=states)


def test_storage_conventions():
    g = _grid()
    assert g.shape == (2, 3) and g.height == 2 and g.width == 3
    # row = r - r0, column = q - q0
    assert g.state(np.array([[-1, 2], [0, 2], [-1, 3], [1, 3], [5, 5], [-2, 2]])).tolist() == \
        [FREE, OCC, UNK, OUT, OUT, OUT]
    assert g.state(Hex(0, 3)).tolist() == [FREE]
    assert g.contains(np.array([[1, 3], [0, 3], [9, 9]])).tolist() == [False, True, False]
    assert g.is_free(np.array([[-1, 2], [0, 2]])).tolist() == [True, False]
    assert g.cells().tolist() == [[-1, 2], [0, 2], [1, 2], [-1, 3], [0, 3], [1, 3]]
    assert g.cells(CellState.FREE).tolist() == [[-1, 2], [1, 2], [0, 3]]
    np.testing.assert_allclose(g.cell_to_world(Hex(-1, 2)), [[0.0, 2 * np.sqrt(3.0)]], atol=1e-12)
    assert g.world_to_cell(np.array([[0.0, 3.4]])).tolist() == [[-1, 2]]


def test_padded_view():
    g = _grid()
    p = g.padded_states().reshape(g.height + 2, g.padded_width)
    assert g.padded_width == 5
    np.testing.assert_array_equal(p[1:-1, 1:-1], g.states)
    assert np.all(p[[0, -1], :] == OUT) and np.all(p[:, [0, -1]] == OUT)
    assert g.neighbour_offsets().tolist() == [1, 5, 4, -1, -5, -4]
    assert g.flat_index(Hex(-1, 2)).tolist() == [6] and g.cell_of_flat(6).tolist() == [[-1, 2]]
    with pytest.raises(ValueError):
        g.flat_index(np.array([[5, 5]]))


@settings(max_examples=40)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(-50, 50), st.integers(-50, 50), st.integers(0, 2**32 - 1))
def test_neighbour_offsets_reach_the_neighbours(h, w, q0, r0, seed):
    states = np.random.default_rng(seed).integers(0, 4, size=(h, w)).astype(np.uint8)
    g = HexGrid(Layout(0.3), q0, r0, states)
    flat = g.padded_states()
    cells = g.cells()
    idx = g.flat_index(cells)
    assert g.cell_of_flat(idx).tolist() == cells.tolist()
    assert [g.flat_of((int(q), int(r))) for q, r in cells] == idx.tolist()
    np.testing.assert_array_equal(flat[idx], g.state(cells))
    nb = neighbours(cells)
    for d, off in enumerate(g.neighbour_offsets()):
        np.testing.assert_array_equal(flat[idx + off], g.state(nb[:, d]))


def test_states_are_copied_read_only_uint8():
    raw = np.zeros((2, 2), dtype=np.int64)
    g = HexGrid(Layout(1.0), 0, 0, raw)
    raw[0, 0] = OCC
    assert g.states.dtype == np.uint8 and g.states[0, 0] == FREE
    with pytest.raises(ValueError):
        g.states[0, 0] = OCC
    h = g.with_states(np.full((2, 2), OCC))
    assert (h.q0, h.r0, h.layout) == (0, 0, g.layout) and np.all(h.states == OCC)


@pytest.mark.parametrize("states", [np.zeros((0, 3)), np.zeros(4), np.zeros((2, 2, 2)),
                                    np.full((2, 2), 4), np.zeros((2, 2), dtype=float)])
def test_bad_states_raise(states):
    with pytest.raises(InvalidGrid):
        HexGrid(Layout(1.0), 0, 0, states)
