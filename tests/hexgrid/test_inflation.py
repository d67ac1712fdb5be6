"""inflate: hand-checked cases, equality with the shapely oracle, monotonicity, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hexgrid_oracle import point_states, random_raster, raster_states
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import (CellState, InvalidRadius, InvalidRegion, Layout, Obstacles, OccupancyRaster,
                     inflate, rasterize, region_for)

FREE, OCC, UNK, OUT = (int(s) for s in CellState)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
coords = st.floats(-2.0, 2.0, allow_nan=False)


@st.composite
def raster_cases(draw):
    res = draw(st.floats(0.05, 0.3))
    raster = random_raster(draw(st.integers(0, 2**32 - 1)), draw(st.integers(6, 20)), draw(st.integers(6, 20)),
                           res, (draw(coords), draw(coords), draw(angles)),
                           draw(st.floats(0.0, 0.15)), draw(st.floats(0.0, 0.1)))
    layout = Layout(res * draw(st.floats(0.8, 4.0)), (draw(coords), draw(coords)), draw(angles))
    return raster, layout


def _inflated(raster, layout, radius, unknown):
    obs = Obstacles.from_raster(raster, unknown)
    return inflate(obs, layout, radius), obs


@settings(max_examples=25, deadline=None)
@given(raster_cases(), st.one_of(st.just(0.0), st.floats(0.0, 0.6)), st.sampled_from(["occupied", "free"]))
def test_raster_inflation_equals_shapely_oracle(case, radius, unknown):
    raster, layout = case
    grid, obs = _inflated(raster, layout, radius, unknown)
    region = (grid.q0, grid.r0, grid.width, grid.height)
    assert region == region_for(obs, layout)
    expected = raster_states(raster, layout, region, radius, unknown)
    np.testing.assert_array_equal(grid.states, expected)


@settings(max_examples=15, deadline=None)
@given(raster_cases(), st.floats(0.0, 0.5), st.floats(0.0, 0.5), st.sampled_from(["occupied", "free"]))
def test_inflation_is_monotone_in_radius(case, a, b, unknown):
    raster, layout = case
    obs = Obstacles.from_raster(raster, unknown)
    small, large = inflate(obs, layout, min(a, b)), inflate(obs, layout, max(a, b))
    assert not np.any((large.states == FREE) & (small.states != FREE))
    # cells not FREE keep their rasterised state unless only the inflation blocks them
    base = rasterize(obs, layout).states
    changed = large.states != base
    assert np.all(base[changed] == FREE) and np.all(large.states[changed] == OCC)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 40), st.floats(0.1, 0.5), coords, coords, angles,
       st.one_of(st.just(0.0), st.floats(0.0, 1.0)))
def test_point_inflation_equals_shapely_oracle(seed, n, r_c, ox, oy, rot, radius):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3.0, 3.0, size=(n, 2))
    bounds = (-3.0123, -2.9871, 3.0311, 2.9733)  # off the cell lattice: no centre on the border
    layout = Layout(r_c, (ox, oy), rot)
    grid = inflate(Obstacles.from_points(pts, bounds), layout, radius)
    region = (grid.q0, grid.r0, grid.width, grid.height)
    np.testing.assert_array_equal(grid.states, point_states(pts, bounds, layout, region, radius))


def test_hand_checked_single_occupied_square():
    # 1 m squares, hexes of apothem 0.25 m: the square [2, 3] x [2, 3] is the only obstacle
    states = np.zeros((6, 6), np.uint8)
    states[2, 2] = OCC
    obs = Obstacles.from_raster(OccupancyRaster(states, 1.0), unknown="free")
    layout = Layout(0.25, origin=(2.5, 2.5))  # cell (0, 0) centred in the square
    hexes = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]])
    # centres at x = 2.5 .. 4.5 step 0.5, vertical sides at centre +- 0.25; square's right side x = 3
    assert rasterize(obs, layout).state(hexes).tolist() == [OCC, OCC, FREE, FREE, FREE]
    # (2, 0) is exactly 0.25 away: "at least the radius" keeps it free at 0.25
    assert inflate(obs, layout, 0.25).state(hexes).tolist() == [OCC, OCC, FREE, FREE, FREE]
    assert inflate(obs, layout, 0.26).state(hexes).tolist() == [OCC, OCC, OCC, FREE, FREE]
    assert inflate(obs, layout, 0.76).state(hexes).tolist() == [OCC, OCC, OCC, OCC, FREE]
    assert inflate(obs, layout, 1.26).state(hexes).tolist() == [OCC] * 5


def test_hand_checked_corner_distance_uses_the_corner_not_the_box():
    # the hexagon's left side is at x = c - 0.25 but the square corner is diagonal from it
    states = np.zeros((8, 8), np.uint8)
    states[2, 2] = OCC  # square [2, 3] x [2, 3]
    obs = Obstacles.from_raster(OccupancyRaster(states, 1.0), unknown="free")
    layout = Layout(0.25, origin=(4.0, 4.0))  # pointy-top: corner 4 (270 deg) at (4, 4 - 0.2887)
    cell = np.array([[0, 0]])
    # nearest hexagon point to the corner (3, 3) is on the lower-left edge; distance is exact
    import shapely
    d = shapely.Polygon(layout.corners(cell)[0]).distance(shapely.box(2, 2, 3, 3))
    assert inflate(obs, layout, d - 1e-6).state(cell)[0] == FREE
    assert inflate(obs, layout, d + 1e-6).state(cell)[0] == OCC


def test_unknown_policy_and_outside():
    states = np.zeros((10, 10), np.uint8)
    states[:, 0] = UNK
    raster = OccupancyRaster(states, 0.1)
    layout = Layout(0.05, origin=(0.55, 0.55))
    cell = np.array([[0, 0]])  # centre in the raster's middle, 0.4+ m from the unknown column
    assert inflate(Obstacles.from_raster(raster, "occupied"), layout, 0.3).state(cell)[0] == FREE
    # the outside counts as an obstacle: within 0.45 m of the border blocks with "occupied"
    assert inflate(Obstacles.from_raster(raster, "occupied"), layout, 0.5).state(cell)[0] == OCC
    assert inflate(Obstacles.from_raster(raster, "free"), layout, 0.5).state(cell)[0] == FREE
    g = inflate(Obstacles.from_raster(raster, "free"), layout, 0.5)
    assert g.state(np.array([[-5, 0]]))[0] == UNK  # overlaps the unknown column: stays UNKNOWN
    assert g.state(np.array([[-40, 0]]))[0] == OUT


@pytest.mark.parametrize("radius", [-0.1, float("nan"), float("inf"), "abc", None])
def test_bad_radius_raises(radius):
    obs = Obstacles.from_raster(OccupancyRaster(np.zeros((4, 4), np.uint8), 0.1))
    with pytest.raises(InvalidRadius) as exc:
        inflate(obs, Layout(0.1), radius)
    assert exc.value.radius is radius or (isinstance(radius, float) and math.isnan(radius))


def test_absurd_region_is_refused_before_allocating():
    obs = Obstacles.from_raster(OccupancyRaster(np.zeros((4, 4), np.uint8), 1000.0))
    with pytest.raises(InvalidRegion) as exc:
        inflate(obs, Layout(0.01), 0.1)
    assert exc.value.cells > 200_000_000
    with pytest.raises(InvalidRegion):
        inflate(obs, Layout(0.01), 0.1, region=(0, 0, 0, 5))


@settings(max_examples=10, deadline=None)
@given(raster_cases(), st.floats(0.0, 0.6), st.sampled_from(["occupied", "free"]))
def test_wide_summed_area_fields_give_the_same_states(case, radius, unknown):
    # large radii relative to the resolution switch the packed table to 32-bit fields; force it
    import hexgrid.rasterization as rz

    raster, layout = case
    obs = Obstacles.from_raster(raster, unknown)
    narrow = inflate(obs, layout, radius)
    saved = rz.PACK16_MAX_COUNT
    rz.PACK16_MAX_COUNT = 0
    try:
        wide = inflate(obs, layout, radius)
    finally:
        rz.PACK16_MAX_COUNT = saved
    np.testing.assert_array_equal(wide.states, narrow.states)
