"""Layout and cell arithmetic: hand-checked conventions (design.md section 3) and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import (DIRECTIONS, Hex, InvalidLayout, Layout, as_cells, cube_round, direction_between,
                     hex_distance, neighbours, rotate_cells, turn)

S3 = math.sqrt(3.0)
ints = st.integers(-1000, 1000)
cells_st = st.tuples(ints, ints)
finite = st.floats(-100.0, 100.0, allow_nan=False)
layouts = st.builds(Layout, st.floats(0.01, 5.0), st.tuples(finite, finite), st.floats(-math.pi, math.pi))


# --- hand-checked conventions -------------------------------------------------------------------

def test_centres():
    lay = Layout(1.0)
    got = lay.cell_to_world(np.array([[0, 0], [1, 0], [0, 1], [-1, 1], [2, -1], [1, 2]]))
    np.testing.assert_allclose(got, [[0, 0], [2, 0], [1, S3], [-1, S3], [3, -S3], [4, 2 * S3]], atol=1e-12)
    # rotation and origin: world = origin + R(theta) (x, y)
    lay = Layout(0.5, origin=(5.0, 6.0), rotation=math.pi / 2)
    np.testing.assert_allclose(lay.cell_to_world(Hex(1, 0)), [[5.0, 7.0]], atol=1e-12)
    np.testing.assert_allclose(lay.cell_to_world(Hex(0, 1)), [[5.0 - 0.5 * S3, 6.5]], atol=1e-12)


def test_directions_and_neighbours():
    assert DIRECTIONS.tolist() == [[1, 0], [0, 1], [-1, 1], [-1, 0], [0, -1], [1, -1]]
    assert neighbours(Hex(2, -3))[0].tolist() == [[3, -3], [2, -2], [1, -2], [1, -3], [2, -4], [3, -4]]
    assert Hex(2, -3).neighbour(4) == Hex(2, -4) and Hex(0, 0).neighbour(7) == Hex(0, 1)
    lay = Layout(1.0, rotation=0.25)
    np.testing.assert_allclose(lay.direction_angle(np.arange(6)), 0.25 + np.radians(60.0 * np.arange(6)))
    assert lay.direction_angle(2) == pytest.approx(0.25 + 2 * math.pi / 3)
    # the direction angle is the bearing from a centre to the neighbour's centre
    c = lay.cell_to_world(neighbours(Hex(3, 1))[0]) - lay.cell_to_world(Hex(3, 1))
    np.testing.assert_allclose(np.arctan2(c[:, 1], c[:, 0]), np.angle(np.exp(1j * lay.direction_angle(np.arange(6)))))
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), 2.0)  # neighbouring centres 2 r_c apart
    assert lay.nearest_direction(0.25 + math.radians(170)) == 3
    assert lay.nearest_direction(0.25 - math.radians(50)) == 5
    assert direction_between(np.array([[0, 0], [4, 4]]), np.array([[-1, 1], [5, 3]])).tolist() == [2, 5]
    with pytest.raises(ValueError):
        direction_between(Hex(0, 0), Hex(2, 0))


def test_corners_and_edges():
    lay = Layout(1.0)
    assert lay.circumradius == pytest.approx(2 / S3)
    corners = lay.corners(Hex(0, 0))[0]
    ang = np.radians(30 + 60 * np.arange(6))
    np.testing.assert_allclose(corners, (2 / S3) * np.stack([np.cos(ang), np.sin(ang)], axis=1), atol=1e-12)
    np.testing.assert_allclose(corners[0], [1.0, 1 / S3])
    np.testing.assert_allclose(corners[1], [0.0, 2 / S3], atol=1e-12)
    # edge d joins corners d-1 and d; its midpoint is r_c along direction d
    np.testing.assert_allclose(lay.edge(Hex(0, 0), 0), [corners[5], corners[0]])
    for d in range(6):
        mid = lay.edge(Hex(0, 0), d).mean(axis=0)
        np.testing.assert_allclose(mid, [math.cos(d * math.pi / 3), math.sin(d * math.pi / 3)], atol=1e-12)


@pytest.mark.parametrize("rotation", [0.0, 0.4, -2.0])
def test_edge_is_shared_with_the_neighbour(rotation):
    lay = Layout(0.7, (1.0, -2.0), rotation)
    cell = Hex(3, -5)
    for d in range(6):
        mine = lay.edge(cell, d)
        theirs = lay.edge(cell.neighbour(d), (d + 3) % 6)
        np.testing.assert_allclose(mine, theirs[::-1], atol=1e-12)


def test_distances_turns_rotation_examples():
    assert hex_distance(np.array([[0, 0], [0, 0], [1, 1]]), np.array([[3, -1], [2, 2], [1, 1]])).tolist() == [3, 4, 0]
    assert Hex(0, 0).distance(Hex(-2, -1)) == 3
    assert [turn(0, d) for d in range(6)] == [0, 1, 2, 3, -2, -1]
    assert turn(5, 0) == 1 and turn(0, 5) == -1 and turn(1, 4) == 3
    assert turn(np.array([0, 2]), np.array([1, 0])).tolist() == [1, -2]
    assert rotate_cells(np.array([[1, 0]]), 1).tolist() == [[0, 1]]
    assert rotate_cells(DIRECTIONS, 1).tolist() == np.roll(DIRECTIONS, -1, axis=0).tolist()
    assert rotate_cells(np.array([[2, -1]]), 3).tolist() == [[-2, 1]]
    assert rotate_cells(np.array([[2, -1]]), -1).tolist() == rotate_cells(np.array([[2, -1]]), 5).tolist()


def test_world_to_cell_examples_and_rounding():
    lay = Layout(1.0)
    # (0, 1.1) is below the top corner (2/sqrt3 = 1.155); (-0.1, 1.2) is nearest to (-1, 1)'s centre
    pts = np.array([[0.0, 0.0], [0.99, 0.0], [1.01, 0.0], [0.0, 1.1], [-0.1, 1.2], [0.6, 0.9]])
    assert lay.world_to_cell(pts).tolist() == [[0, 0], [0, 0], [1, 0], [0, 0], [-1, 1], [0, 1]]
    assert cube_round(np.array([[0.4, 0.4], [-0.3, 0.6], [1.0, -2.0]])).tolist() == [[0, 1], [0, 0], [1, -2]]


def test_hex_value_and_as_cells():
    assert Hex(1, 2) + Hex(3, -1) == Hex(4, 1) and Hex(1, 2) - Hex(3, -1) == Hex(-2, 3)
    assert Hex(1, 2).as_array().tolist() == [1, 2] and sorted([Hex(1, 0), Hex(0, 5)])[0] == Hex(0, 5)
    assert as_cells(Hex(1, 2)).tolist() == [[1, 2]] and as_cells((3, 4)).tolist() == [[3, 4]]
    assert as_cells(np.array([[1.0, 2.0]])).dtype == np.int64
    for bad in (np.zeros((2, 3)), np.array([[0.5, 1.0]]), np.array([[np.nan, 1.0]])):
        with pytest.raises(ValueError):
            as_cells(bad)


@pytest.mark.parametrize("kwargs", [dict(r_c=0.0), dict(r_c=-1.0), dict(r_c=float("nan")), dict(r_c=float("inf")),
                                    dict(r_c=1.0, origin=(float("nan"), 0.0)), dict(r_c=1.0, rotation=float("inf"))])
def test_invalid_layout_raises(kwargs):
    with pytest.raises(InvalidLayout):
        Layout(**kwargs)


def test_nan_points_raise():
    with pytest.raises(ValueError, match="finite"):
        Layout(1.0).world_to_cell(np.array([[0.0, np.nan]]))


# --- properties -----------------------------------------------------------------------------------

@settings(max_examples=60)
@given(layouts, st.lists(st.tuples(finite, finite), min_size=1, max_size=20))
def test_world_cell_world_round_trip_stays_in_the_hexagon(lay, pts):
    p = np.array(pts)
    cells = lay.world_to_cell(p)
    d_own = np.linalg.norm(p - lay.cell_to_world(cells), axis=1)
    tol = 1e-9 * (1.0 + np.abs(p).max())
    assert np.all(d_own <= lay.circumradius + tol)
    # a hexagon is the Voronoi cell of its centre: no neighbour's centre is nearer
    nb = lay.cell_to_world(neighbours(cells).reshape(-1, 2)).reshape(-1, 6, 2)
    d_nb = np.linalg.norm(p[:, None, :] - nb, axis=2)
    assert np.all(d_own[:, None] <= d_nb + tol)


@settings(max_examples=60)
@given(layouts, st.lists(cells_st, min_size=1, max_size=20))
def test_cell_world_cell_identity(lay, cells):
    c = np.array(cells)
    assert lay.world_to_cell(lay.cell_to_world(c)).tolist() == c.tolist()


@settings(max_examples=100)
@given(cells_st, cells_st, cells_st)
def test_hex_distance_is_a_metric(a, b, c):
    a, b, c = (np.array([x]) for x in (a, b, c))
    ab, ba = hex_distance(a, b)[0], hex_distance(b, a)[0]
    assert ab == ba >= 0 and (ab == 0) == np.array_equal(a, b)
    assert hex_distance(a, c)[0] <= ab + hex_distance(b, c)[0]
    assert np.all(hex_distance(neighbours(a)[0], np.repeat(a, 6, axis=0)) == 1)


@settings(max_examples=100)
@given(st.lists(cells_st, min_size=1, max_size=10), st.integers(-12, 12))
def test_rotation(cells, k):
    c = np.array(cells)
    assert rotate_cells(c, 6).tolist() == c.tolist()
    r = c
    for _ in range(6):
        r = rotate_cells(r, 1)
    assert r.tolist() == c.tolist()
    assert rotate_cells(rotate_cells(c, k), -k).tolist() == c.tolist()
    origin = np.zeros_like(c)
    assert hex_distance(rotate_cells(c, k), origin).tolist() == hex_distance(c, origin).tolist()
    # geometrically a rotation by k * 60 deg about cell (0, 0)'s centre
    lay = Layout(1.0)
    a = k * math.pi / 3
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    np.testing.assert_allclose(lay.cell_to_world(rotate_cells(c, k)), lay.cell_to_world(c) @ rot.T, atol=1e-6)


@settings(max_examples=100)
@given(st.integers(-20, 20), st.integers(-20, 20))
def test_turn_arithmetic(a, b):
    t = turn(a, b)
    assert -2 <= t <= 3 and (a + t - b) % 6 == 0
    if t != 3:
        assert turn(b, a) == -t
