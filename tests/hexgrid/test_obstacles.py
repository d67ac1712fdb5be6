"""Obstacles: construction, validation and exact distance against shapely."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hexgrid_oracle import random_raster, squares
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import CellState, InvalidObstacles, Obstacles, OccupancyRaster


def _oracle_distance(raster: OccupancyRaster, unknown: str, q: np.ndarray) -> np.ndarray:
    st_ = raster.states
    obstacle = (st_ == CellState.OCCUPIED) | ((st_ == CellState.UNKNOWN) & (unknown == "occupied"))
    pts = shapely.points(q)
    d = np.full(len(q), np.inf)
    if obstacle.any():
        d = shapely.distance(pts, shapely.union_all(squares(raster)[obstacle]))
    if unknown == "occupied":
        rect = shapely.Polygon(raster.corners_world())
        d_out = np.where(shapely.contains(rect, pts), shapely.distance(pts, rect.exterior), 0.0)
        d = np.minimum(d, d_out)
    return d


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 20), st.integers(1, 20), st.floats(0.05, 0.5),
       st.floats(-math.pi, math.pi), st.floats(0.0, 0.3), st.floats(0.0, 0.2),
       st.sampled_from(["occupied", "free"]))
def test_raster_distance_equals_shapely(seed, rows, cols, res, yaw, p_occ, p_unk, unknown):
    raster = random_raster(seed, rows, cols, res, (0.3, -0.2, yaw), p_occ, p_unk)
    obs = Obstacles.from_raster(raster, unknown)
    rng = np.random.default_rng(seed)
    span = max(rows, cols) * res
    q = rng.uniform(-3 * span, 4 * span, size=(200, 2))
    np.testing.assert_allclose(obs.distance(q), _oracle_distance(raster, unknown, q), rtol=1e-9, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60))
def test_point_distance_equals_brute_force(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 2))
    q = rng.normal(scale=3.0, size=(100, 2))
    expected = np.linalg.norm(q[:, None, :] - pts[None, :, :], axis=2).min(axis=1)
    np.testing.assert_allclose(Obstacles.from_points(pts).distance(q), expected, rtol=1e-12)


def test_hand_checked_raster_distance():
    states = np.zeros((5, 5), np.uint8)
    states[2, 2] = CellState.OCCUPIED  # square [2, 3]^2
    states[0, 4] = CellState.UNKNOWN  # square [4, 5] x [0, 1]
    raster = OccupancyRaster(states, 1.0)
    free = Obstacles.from_raster(raster, unknown="free")
    q = np.array([[2.5, 2.5], [3.0, 2.5], [4.0, 2.5], [4.0, 4.0], [0.5, 0.5], [-1.0, 2.5], [4.5, 0.5]])
    np.testing.assert_allclose(free.distance(q), [0.0, 0.0, 1.0, math.sqrt(2.0), 1.5 * math.sqrt(2.0), 3.0, 1.5 * math.sqrt(2.0)])
    occ = Obstacles.from_raster(raster, unknown="occupied")
    # the outside and the unknown square are obstacles now
    np.testing.assert_allclose(occ.distance(q), [0.0, 0.0, 1.0, 1.0, 0.5, 0.0, 0.0])


def test_hand_checked_rotated_raster_distance():
    states = np.ones((1, 1), np.uint8)  # one occupied square of 2 m, rotated 90 deg about (1, 1)
    raster = OccupancyRaster(states, 2.0, (1.0, 1.0, math.pi / 2))  # covers x in [-1, 1], y in [1, 3]
    obs = Obstacles.from_raster(raster, unknown="free")
    np.testing.assert_allclose(obs.distance(np.array([[0.0, 0.0], [4.0, 2.0], [2.0, 4.0]])),
                               [1.0, 3.0, math.sqrt(2.0)], atol=1e-12)


def test_far_query_beyond_a_long_wall_uses_exact_candidates():
    # a 1 x 200 wall; from far in front the 8 nearest centres all lie close; the answer is exact
    states = np.zeros((3, 200), np.uint8)
    states[1, :] = CellState.OCCUPIED
    obs = Obstacles.from_raster(OccupancyRaster(states, 0.1), unknown="free")
    q = np.array([[10.05, 50.0], [-7.0, 0.15], [30.0, -4.0]])
    expected = [50.0 - 0.2, 7.0, math.hypot(10.0, 4.0 + 0.1)]
    np.testing.assert_allclose(obs.distance(q), expected, rtol=1e-12)


def test_empty_obstacles_give_infinity():
    assert np.all(np.isinf(Obstacles.from_points(np.zeros((0, 2)), bounds=(0, 0, 1, 1)).distance([[0.0, 0.0]])))
    raster = OccupancyRaster(np.zeros((3, 3), np.uint8), 1.0)
    assert np.all(np.isinf(Obstacles.from_raster(raster, "free").distance(np.array([[1.0, 1.0], [9.0, 9.0]]))))
    np.testing.assert_allclose(Obstacles.from_raster(raster, "occupied").distance(np.array([[1.0, 1.5]])), [1.0])


@pytest.mark.parametrize("q", [[[np.nan, 0.0]], [[0.0, np.inf]], np.zeros((3, 3))])
def test_bad_queries_raise(q):
    obs = Obstacles.from_points(np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError):
        obs.distance(np.asarray(q))


def test_bad_construction_raises():
    with pytest.raises(InvalidObstacles, match="not finite"):
        Obstacles.from_points(np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(InvalidObstacles, match="shape"):
        Obstacles.from_points(np.zeros((4, 3)))
    with pytest.raises(InvalidObstacles, match="bounds"):
        Obstacles.from_points(np.zeros((0, 2)))
    with pytest.raises(InvalidObstacles, match="bounds"):
        Obstacles.from_points(np.zeros((1, 2)), bounds=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(InvalidObstacles, match="unknown"):
        Obstacles.from_raster(OccupancyRaster(np.zeros((2, 2), np.uint8), 1.0), unknown="maybe")
    with pytest.raises(InvalidObstacles, match="OccupancyRaster"):
        Obstacles.from_raster(np.zeros((2, 2), np.uint8))
    with pytest.raises(InvalidObstacles, match="exactly one"):
        Obstacles()


def test_values_are_frozen_and_points_copied():
    pts = np.array([[1.0, 2.0]])
    obs = Obstacles.from_points(pts)
    pts[0, 0] = 99.0
    assert obs.points[0, 0] == 1.0
    assert obs.bounds == (1.0, 2.0, 1.0, 2.0)
    with pytest.raises(ValueError):
        obs.points[0, 0] = 5.0
    with pytest.raises(AttributeError):
        obs.unknown = "free"
