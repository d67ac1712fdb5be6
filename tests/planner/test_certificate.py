"""planner.certificate against shapely and brute force, and every failure it must catch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from hexgrid import Layout
from planner.certificate import arc_segment_distance, certify, corridor_boundary, dense_samples
from planner.primitive_costs import C3_RATIO
from planner.random_paths import random_admissible_cells
from planner.results import Pose, SmoothPath
from planner.smoothing import sample_arcs, smooth

LAYOUT = Layout(1.0)
R_MIN = C3_RATIO


class PointObstacles:
    """Test stand-in for hexgrid.Obstacles: distance to the nearest of a few points."""

    def __init__(self, pts: np.ndarray) -> None:
        self.pts = np.asarray(pts, dtype=float)

    def distance(self, xy: np.ndarray) -> np.ndarray:
        return np.min(np.linalg.norm(xy[:, None, :] - self.pts[None, :, :], axis=2), axis=1)


def _path(arcs: np.ndarray, spacing: float = 0.25) -> SmoothPath:
    return SmoothPath(arcs, *sample_arcs(arcs, spacing))


def _straight_cells(n: int) -> np.ndarray:
    return np.array([[i, 0] for i in range(n)])


def _union(layout, cells):
    return shapely.union_all([Polygon(p) for p in layout.corners(cells)], grid_size=1e-9)


# --- exact geometry against brute force ----------------------------------------------------------


def test_arc_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(0)
    n = 400
    arcs = np.column_stack(
        [rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(0.1, 4, n)]
    )
    arcs[:40, 3] = 0.0  # straight pieces
    a = rng.uniform(-3, 3, (n, 2))
    b = a + rng.uniform(-2, 2, (n, 2))
    exact = arc_segment_distance(arcs, a, b)
    pts, piece = dense_samples(arcs, 1e-3)
    for i in range(n):
        line = LineString(pts[piece == i])
        d = line.distance(LineString([a[i], b[i]]))
        # chords of 1e-3 are within k * 1e-6 / 8 of the arc
        assert abs(exact[i] - d) <= 1e-6


def test_corridor_boundary_is_the_union_boundary():
    rng = np.random.default_rng(1)
    cells = random_admissible_cells(rng, 30)
    segs = corridor_boundary(LAYOUT, cells)
    union = _union(LAYOUT, cells)
    assert sum(np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)) == pytest.approx(union.boundary.length, rel=1e-9)
    for a, b in segs:
        assert union.boundary.distance(Point(0.5 * (a + b))) < 1e-9


# --- certificates of smoother output against shapely ---------------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_certificate_agrees_with_shapely(seed):
    rng = np.random.default_rng(seed)
    lay = Layout(float(rng.uniform(0.5, 2.0)), origin=tuple(rng.uniform(-5, 5, 2)), rotation=float(rng.uniform(-3, 3)))
    cells = random_admissible_cells(rng, int(rng.integers(5, 60)))
    r_min = R_MIN * lay.r_c
    res = smooth(lay, cells, r_min)
    assert res.ok
    start = tuple(res.path.arcs[0, :3])
    cert = certify(res.path, lay, cells, r_min, start_pose=start)
    assert cert.ok, cert.reasons
    union = _union(lay, cells)
    pts, _ = dense_samples(res.path.arcs, 1e-3 * lay.r_c)
    line = LineString(pts)
    assert union.contains(line)
    d_shapely = union.boundary.distance(line)
    # exact arcs vs a 1e-3 r_c polyline: sagitta < 1e-6 r_c
    assert cert.min_margin_to_corridor == pytest.approx(d_shapely, abs=1e-5 * lay.r_c)
    assert cert.min_margin_to_corridor >= 0.01 * lay.r_c * (1 - 1e-6)  # the smoother's margin
    assert cert.length == pytest.approx(line.length, rel=1e-6)
    assert cert.max_abs_kappa <= 1 / r_min * (1 + 1e-9)
    assert cert.max_heading_jump <= 1e-9
    assert cert.end_in_goal_cell


# --- failures the certificate must catch ---------------------------------------------------------


def _good():
    cells = _straight_cells(6)
    res = smooth(LAYOUT, cells, R_MIN)
    return cells, res.path


def test_good_path_is_ok_and_reports_fields():
    cells, path = _good()
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=Pose(0.0, 0.0, 0.0))
    assert cert.ok and cert.reasons == ()
    d = cert.as_dict()
    assert d["ok"] is True and d["kappa_limit"] == pytest.approx(1 / R_MIN)
    assert cert.min_clearance is None and cert.goal_yaw_error is None


def test_curvature_above_the_limit():
    cells = _straight_cells(6)
    arcs = np.array([[0.0, 0.0, 0.0, 0.0, 2.0], [2.0, 0.0, 0.0, 0.31, 0.3], [2.0, 0.0, 0.0, 0.0, 0.0]])
    arcs[2, :3] = [*sample_arcs(arcs[1:2], 0.01)[1][-1:], *sample_arcs(arcs[1:2], 0.01)[2][-1:], sample_arcs(arcs[1:2], 0.01)[3][-1]]
    arcs[2, 4] = 7.0
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, 0, 0))
    assert not cert.ok and any("kappa" in r for r in cert.reasons)
    assert cert.max_abs_kappa == pytest.approx(0.31)


def test_heading_jump_and_gap():
    cells = _straight_cells(6)
    arcs = np.array([[0.0, 0.0, 0.0, 0.0, 3.0], [3.0, 0.0, 0.01, 0.0, 5.0]])
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, 0, 0))
    assert not cert.ok and cert.max_heading_jump == pytest.approx(0.01)
    arcs = np.array([[0.0, 0.0, 0.0, 0.0, 3.0], [3.1, 0.0, 0.0, 0.0, 5.0]])
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, 0, 0))
    assert not cert.ok and any("gap" in r for r in cert.reasons)


def test_leaving_the_corridor():
    cells = np.array([[0, 0], [1, 0], [2, 0], [2, 1]])
    # a straight cut from (0,0) towards the last cell crosses cells that are not in the path
    c3 = LAYOUT.cell_to_world(cells[-1:])[0]
    yaw = math.atan2(c3[1], c3[0])
    arcs = np.array([[0.0, 0.0, yaw, 0.0, float(np.hypot(*c3))]])
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, 0, yaw))
    union = _union(LAYOUT, cells)
    assert not union.contains(LineString([(0, 0), tuple(c3)]))
    assert not cert.ok and cert.min_margin_to_corridor < 0
    assert "leaves" in " ".join(cert.reasons)


def test_touching_the_boundary():
    cells = _straight_cells(4)
    R = 2 / math.sqrt(3)
    # along the line y = -R/2 of the row's lower edges: it touches the boundary at the corners
    arcs = np.array([[0.0, -R / 2, 0.0, 0.0, 6.0]])
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, -R / 2, 0))
    assert cert.min_margin_to_corridor <= 0.0
    assert not cert.ok
    # a hair inside it is fine, and the margin says how much
    arcs[0, 1] += 1e-9
    cert = certify(_path(arcs), LAYOUT, cells, R_MIN, start_pose=(0, -R / 2 + 1e-9, 0))
    assert cert.ok and cert.min_margin_to_corridor == pytest.approx(1e-9, rel=1e-3)


def test_start_pose_end_cell_and_goal_yaw():
    cells, path = _good()
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0.1, 0.0, 0.0))
    assert not cert.ok and cert.start_position_error == pytest.approx(0.1)
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0.0, 0.0, 0.2))
    assert not cert.ok and cert.start_yaw_error == pytest.approx(0.2)
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0.0, 0.0, None))
    assert cert.ok and cert.start_yaw_error is None
    cert = certify(path, LAYOUT, cells[:-1], R_MIN, start_pose=(0.0, 0.0, 0.0))
    assert not cert.ok and not cert.end_in_goal_cell
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0), goal_yaw=0.5, goal_yaw_tolerance=0.1)
    assert not cert.ok and cert.goal_yaw_error == pytest.approx(0.5)
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0), goal_yaw=0.05, goal_yaw_tolerance=0.1)
    assert cert.ok


def test_samples_must_match_the_arcs():
    cells, path = _good()
    bad = SmoothPath(path.arcs, path.s, path.x, path.y + 1e-3, path.yaw, path.kappa)
    cert = certify(bad, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0))
    assert not cert.ok and any("samples" in r for r in cert.reasons)


def test_clearance_to_obstacles():
    cells, path = _good()
    obs = PointObstacles([[4.0, 1.5], [20.0, 20.0]])
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0), obstacles=obs, footprint_radius=1.0)
    assert cert.ok and cert.min_clearance == pytest.approx(1.5, abs=1e-3)
    cert = certify(path, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0), obstacles=obs, footprint_radius=2.0)
    assert not cert.ok and any("clearance" in r for r in cert.reasons)


def test_empty_or_broken_path():
    cells = _straight_cells(3)
    empty = SmoothPath(np.zeros((0, 5)), *(np.zeros(0),) * 5)
    cert = certify(empty, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0))
    assert not cert.ok and cert.reasons
    nan = SmoothPath(np.array([[0.0, 0.0, 0.0, math.nan, 1.0]]), *(np.zeros(1),) * 5)
    assert not certify(nan, LAYOUT, cells, R_MIN, start_pose=(0, 0, 0)).ok
