"""rasterize and region_for: hand-checked cases, the shapely oracle, explicit regions, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hexgrid_oracle import point_states, random_raster, raster_states
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import (CellState, InvalidObstacles, InvalidRegion, Layout, Obstacles, OccupancyRaster,
                     inflate, rasterize, region_for)

FREE, OCC, UNK, OUT = (int(s) for s in CellState)


def test_hand_checked_raster_rule():
    # 1 m squares; hexes of apothem 0.25 m (vertical sides at centre +- 0.25, tips at +- 0.2887)
    states = np.zeros((4, 4), np.uint8)
    states[1, 1] = OCC  # [1, 2] x [1, 2]
    states[1, 3] = UNK  # [3, 4] x [1, 2]
    obs = Obstacles.from_raster(OccupancyRaster(states, 1.0))
    layout = Layout(0.25, origin=(0.5, 1.5))  # cell (q, 0) centred at x = 0.5 + 0.5 q, y = 1.5
    g = rasterize(obs, layout)
    cells = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [5, 0], [6, 0], [7, 0], [-2, 0], [-3, 0]])
    # x-extents: q0 [0.25,0.75] free; q1 [0.75,1.25] overlaps the occupied square; q2 inside it;
    # q3 [1.75,2.25] overlaps it; q4 [2.25,2.75] free; q5 [2.75,3.25] overlaps unknown;
    # q6 [3.25,3.75] in unknown; q7 [3.75,4.25] sticks out of the raster: unknown;
    # q-2 [-0.75,-0.25] outside; q-3 further outside
    assert g.state(cells).tolist() == [FREE, OCC, OCC, OCC, FREE, UNK, UNK, UNK, OUT, OUT]


def test_touching_is_not_overlapping():
    # a hexagon whose vertical side lies exactly on the occupied square's side stays free
    states = np.zeros((3, 3), np.uint8)
    states[1, 0] = OCC  # [0, 1] x [1, 2]
    obs = Obstacles.from_raster(OccupancyRaster(states, 1.0))
    layout = Layout(0.5, origin=(1.5, 1.5))  # x-extent [1, 2], y-extent [0.92, 2.08]
    assert rasterize(obs, layout).state(np.array([[0, 0]]))[0] == FREE


def test_hand_checked_points_rule():
    layout = Layout(0.5)
    pts = np.array([[0.1, 0.1], [2.0, 0.0], [2.05, -0.05]])  # cells (0, 0) and (2, 0)
    g = rasterize(Obstacles.from_points(pts, bounds=(-1.0, -1.0, 3.0, 1.0)), layout)
    assert g.state(np.array([[0, 0], [2, 0], [1, 0], [3, 0], [0, 1], [5, 0], [0, 3]])).tolist() == \
        [OCC, OCC, FREE, FREE, FREE, OUT, OUT]
    assert np.count_nonzero(g.states == OCC) == 2


def test_region_for_covers_every_overlapping_hexagon():
    raster = OccupancyRaster(np.zeros((10, 30), np.uint8), 0.1, (1.0, 2.0, 0.7))
    layout = Layout(0.2, (0.3, -0.4), 0.3)
    q0, r0, width, height = region_for(Obstacles.from_raster(raster), layout)
    g = rasterize(Obstacles.from_raster(raster), layout)
    assert (g.q0, g.r0, g.width, g.height) == (q0, r0, width, height)
    # the border rows and columns of the region are OUTSIDE: nothing was cut off
    assert np.all(g.states[[0, -1], :] == OUT) and np.all(g.states[:, [0, -1]] == OUT)


def test_explicit_region_is_a_window_of_the_default():
    raster = random_raster(3, 12, 15, 0.1, (0.0, 0.0, 0.4), 0.1, 0.05)
    obs = Obstacles.from_raster(raster)
    layout = Layout(0.13, (0.2, 0.1), 0.2)
    full = inflate(obs, layout, 0.2)
    part = inflate(obs, layout, 0.2, region=(full.q0 + 2, full.r0 + 3, 5, 4))
    np.testing.assert_array_equal(part.states, full.states[3:7, 2:7])
    assert (part.q0, part.r0) == (full.q0 + 2, full.r0 + 3)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(6, 20), st.integers(6, 20), st.floats(0.05, 0.3),
       st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi), st.floats(0.8, 4.0))
def test_rasterize_equals_shapely_oracle(seed, rows, cols, res, yaw, rot, scale):
    raster = random_raster(seed, rows, cols, res, (0.1, -0.3, yaw), 0.15, 0.1)
    layout = Layout(res * scale, (0.05, 0.2), rot)
    g = rasterize(Obstacles.from_raster(raster, "free"), layout)
    region = (g.q0, g.r0, g.width, g.height)
    np.testing.assert_array_equal(g.states, raster_states(raster, layout, region, 0.0, "free"))
    # the unknown policy only matters for the inflation
    np.testing.assert_array_equal(rasterize(Obstacles.from_raster(raster, "occupied"), layout).states, g.states)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 50), st.floats(0.05, 0.6), st.floats(-math.pi, math.pi))
def test_rasterize_points_equals_shapely_oracle(seed, n, r_c, rot):
    pts = np.random.default_rng(seed).uniform(-2.0, 2.0, size=(n, 2))
    layout = Layout(r_c, (0.123, -0.077), rot)
    obs = Obstacles.from_points(pts)  # bounds: the points' own bounding box
    g = rasterize(obs, layout)
    region = (g.q0, g.r0, g.width, g.height)
    np.testing.assert_array_equal(g.states, point_states(pts, obs.bounds, layout, region, 0.0))
    assert np.all(g.is_free(layout.world_to_cell(pts)) == False)  # noqa: E712


def test_bad_input_raises():
    raster_obs = Obstacles.from_raster(OccupancyRaster(np.zeros((3, 3), np.uint8), 1.0))
    with pytest.raises(InvalidObstacles):
        rasterize(np.zeros((3, 3), np.uint8), Layout(1.0))
    for region in [(0, 0, 0, 3), (0, 0, 3, -1), (0, 0, 3), (0.5, 0, 3, 3)]:
        with pytest.raises(InvalidRegion):
            rasterize(raster_obs, Layout(1.0), region=region)
    with pytest.raises(InvalidRegion) as exc:
        rasterize(raster_obs, Layout(1.0), region=(0, 0, 20_000, 20_000))
    assert exc.value.cells == 400_000_000
    with pytest.raises(InvalidObstacles, match="not finite"):
        Obstacles.from_points(np.array([[0.0, np.nan]]))


def test_empty_point_set_gives_free_cells_inside_the_bounds():
    obs = Obstacles.from_points(np.zeros((0, 2)), bounds=(0.0, 0.0, 2.0, 1.0))
    layout = Layout(0.25)
    g = rasterize(obs, layout)
    centres = layout.cell_to_world(g.cells())
    inside = (centres[:, 0] >= 0) & (centres[:, 0] <= 2) & (centres[:, 1] >= 0) & (centres[:, 1] <= 1)
    np.testing.assert_array_equal(g.states.ravel(), np.where(inside, FREE, OUT))
    np.testing.assert_array_equal(inflate(obs, layout, 0.7).states, g.states)
