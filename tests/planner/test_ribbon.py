"""planner.ribbon: portals and boundary chains of a grid path, with the inward margin."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from hexgrid import Layout
from planner.random_paths import random_admissible_cells
from planner.ribbon import RibbonError, build_corridor

SQ3 = math.sqrt(3.0)


def _cell_polygon_from_chains(cor, i):
    """Re-assemble cell i's region from its chains (counter-clockwise: R_exit, L_exit, left chain,
    L_entry, R_entry, right chain)."""
    left = cor.left_segments[i, : cor.n_left[i]]
    right = cor.right_segments[i, : cor.n_right[i]]
    pts = [*left[:, 0], left[-1, 1], *right[:, 0], right[-1, 1]]
    return Polygon(pts)


def test_straight_portal_hand_checked():
    lay = Layout(1.0)
    cor = build_corridor(lay, np.array([[0, 0], [1, 0], [2, 0]]))
    R = 2 / SQ3
    # portal between (0,0) and (1,0): the edge at x = r_c, left end up (travel is +x)
    np.testing.assert_allclose(cor.portals[0], [[1.0, R / 2], [1.0, -R / 2]], atol=1e-12)
    np.testing.assert_allclose(cor.portals[1], [[3.0, R / 2], [3.0, -R / 2]], atol=1e-12)
    # a straight cell keeps two edges on each side
    assert list(cor.n_left) == [2, 2, 2] and list(cor.n_right) == [2, 2, 2]
    np.testing.assert_array_equal(cor.directions, [0, 0])
    np.testing.assert_array_equal(cor.turns, [0])
    # chains run from the exit's left end counter-clockwise; all left vertices lie at y > 0
    assert np.all(cor.left_segments[:, :2, :, 1] > 0)
    assert np.all(cor.right_segments[:, :2, :, 1] < 0)
    # the virtual start/end edges are the back edge of c0 and the far edge of c2
    np.testing.assert_allclose(cor.start_edge, [[-1.0, R / 2], [-1.0, -R / 2]], atol=1e-12)
    np.testing.assert_allclose(cor.end_edge, [[5.0, R / 2], [5.0, -R / 2]], atol=1e-12)


def test_turn_splits_edges_between_sides():
    # a 60 deg left turn in cell 1 leaves one edge on the left, three on the right
    cor = build_corridor(Layout(1.0), np.array([[0, 0], [1, 0], [1, 1]]))
    assert cor.n_left[1] == 1 and cor.n_right[1] == 3
    cor = build_corridor(Layout(1.0), np.array([[0, 0], [1, 0], [2, -1]]))
    assert cor.n_left[1] == 3 and cor.n_right[1] == 1


def test_margin_shrinks_portals_and_moves_chains_inward():
    lay = Layout(2.0)
    m = 0.1
    cells = np.array([[0, 0], [1, 0], [1, 1], [0, 2]])
    cor = build_corridor(lay, cells, margin=m)
    # portal length: circumradius minus 2 m / sin(120 deg) ... i.e. m * 2/sqrt(3) at each end
    plen = np.linalg.norm(cor.portals[:, 0] - cor.portals[:, 1], axis=1)
    np.testing.assert_allclose(plen, lay.circumradius - 4 * m / SQ3, atol=1e-12)
    # portal ends stay on the raw shared edge
    for j in range(len(cells) - 1):
        raw = lay.edge(cells[j], int(cor.directions[j]))
        for p in cor.portals[j]:
            e, w = raw[1] - raw[0], p - raw[0]
            assert abs(e[0] * w[1] - e[1] * w[0]) < 1e-12
    # every chain edge lies on its hexagon edge's line moved inward by m
    centres = lay.cell_to_world(cells)
    for i in range(len(cells)):
        for segs, n in ((cor.left_segments, cor.n_left), (cor.right_segments, cor.n_right)):
            for a, b in segs[i, : n[i]]:
                t = (b - a) / np.linalg.norm(b - a)
                dist_line = abs(t[0] * (centres[i, 1] - a[1]) - t[1] * (centres[i, 0] - a[0]))
                assert dist_line == pytest.approx(lay.r_c - m, abs=1e-12)


def test_chains_and_portals_close_each_cell():
    rng = np.random.default_rng(3)
    lay = Layout(1.5, origin=(2.0, -1.0), rotation=0.4)
    for _ in range(20):
        cells = random_admissible_cells(rng, int(rng.integers(2, 30)))
        cor = build_corridor(lay, cells, margin=0.02)
        hexes = lay.corners(cells)
        for i in range(len(cells)):
            poly = _cell_polygon_from_chains(cor, i)
            assert poly.is_valid
            np.testing.assert_allclose(poly.area, Polygon(cor.polygons[i]).area, rtol=1e-9)
            assert Polygon(hexes[i]).buffer(1e-9).contains(poly)
        # consecutive cells share their portal: the exit of i is the entry of i+1
        for j in range(len(cells) - 1):
            l_in = cor.left_segments[j + 1, cor.n_left[j + 1] - 1, 1]
            r_in = cor.right_segments[j + 1, 0, 0]
            np.testing.assert_allclose(l_in, cor.portals[j, 0], atol=1e-12)
            np.testing.assert_allclose(r_in, cor.portals[j, 1], atol=1e-12)


def _touches_itself(cells):
    d = np.abs(cells[:, None, :] - cells[None, :, :])
    dist = (d[..., 0] + d[..., 1] + np.abs((cells[:, None, 0] - cells[None, :, 0]) + (cells[:, None, 1] - cells[None, :, 1]))) // 2
    i, j = np.nonzero(dist == 1)
    return bool(np.any(np.abs(i - j) > 1))


def test_chains_bound_the_union_counter_clockwise():
    rng = np.random.default_rng(5)
    lay = Layout(1.0, rotation=0.2)
    checked = 0
    while checked < 5:
        cells = random_admissible_cells(rng, 40)
        if _touches_itself(cells):
            continue
        cor = build_corridor(lay, cells)
        ring = np.concatenate([cor.right_chain(), cor.left_chain()[::-1]])
        x, y = ring[:, 0], ring[:, 1]
        signed = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        union = shapely.union_all([Polygon(p) for p in lay.corners(cells)], grid_size=1e-9)
        # right side forward, left side back: counter-clockwise, enclosing exactly the cells
        assert signed == pytest.approx(union.area, rel=1e-9)
        checked += 1


def test_rotated_layout_rotates_corridor():
    cells = np.array([[0, 0], [1, 0], [2, -1], [3, -1], [3, 0]])
    base = build_corridor(Layout(1.0), cells, margin=0.05)
    th = 0.7
    rot = build_corridor(Layout(1.0, origin=(0.0, 0.0), rotation=th), cells, margin=0.05)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    np.testing.assert_allclose(rot.portals, base.portals @ R.T, atol=1e-12)
    np.testing.assert_allclose(rot.left_segments, base.left_segments @ R.T, atol=1e-12)


@pytest.mark.parametrize(
    "cells, message",
    [
        ([[0, 0], [2, 0]], "not neighbours"),
        ([[0, 0], [1, 0], [0, 0]], "reverses"),
        (np.zeros((0, 2), dtype=int), "at least one cell"),
    ],
)
def test_bad_paths_raise(cells, message):
    with pytest.raises(RibbonError, match=message):
        build_corridor(Layout(1.0), np.array(cells))


def test_bad_margin_raises():
    with pytest.raises(ValueError, match="margin"):
        build_corridor(Layout(1.0), np.array([[0, 0], [1, 0]]), margin=0.6)
    with pytest.raises(ValueError, match="margin"):
        build_corridor(Layout(1.0), np.array([[0, 0], [1, 0]]), margin=-0.1)
