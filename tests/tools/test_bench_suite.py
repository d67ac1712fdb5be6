"""tools.bench: metrics on known curves, scenario loading, report splicing, and the --quick suite
as a smoke test (rows for every installed peer; OMPL / pyastar2d rows skipped when absent)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tools.bench import metrics as M
from tools.bench.__main__ import main
from tools.bench.peers import chaikin, default_peers
from tools.bench.report import SECTION, write_section
from tools.bench.scenarios import (
    SCENARIO_FILE,
    MapRaster,
    ScenarioError,
    load_movingai,
    load_ros_map,
    load_scenarios,
)

# --- metrics on known curves -------------------------------------------------------------------


@pytest.mark.parametrize("radius", [0.5, 2.0, 7.5])
def test_circle_has_curvature_one_over_radius(radius):
    t = np.linspace(0.0, 1.5 * math.pi, 400)
    xy = np.stack([3.0 + radius * np.cos(t), -1.0 + radius * np.sin(t)], axis=1)  # counter-clockwise
    k = M.discrete_curvature(xy)
    assert np.allclose(k, 1.0 / radius, rtol=1e-9)
    assert np.allclose(M.discrete_curvature(xy[::-1]), -1.0 / radius, rtol=1e-9)  # clockwise: negative


def test_arc_points_sample_the_arc_exactly():
    # quarter circle of radius 2 from (0, 0) heading +x turning left, then 3 m straight
    arcs = np.array([[0.0, 0.0, 0.0, 0.5, math.pi], [2.0, 2.0, math.pi / 2, 0.0, 3.0]])
    p = M.arc_points(arcs, 0.05)
    gaps = np.hypot(*np.diff(p, axis=0).T)
    assert gaps.max() <= 0.05 + 1e-12
    on_arc = p[: int(math.ceil(math.pi / 0.05)) + 1]
    assert np.allclose(np.hypot(on_arc[:, 0], on_arc[:, 1] - 2.0), 2.0)
    assert np.allclose(p[-1], [2.0, 5.0])
    assert M.path_length(p) == pytest.approx(math.pi + 3.0, rel=1e-3)
    assert np.abs(M.discrete_curvature(p)).max() <= 0.5 * (1 + 1e-9)


def test_straight_line_has_zero_curvature_and_exact_length():
    xy = M.densify(np.array([[0.0, 0.0], [3.0, 4.0]]), 0.05)
    assert np.allclose(M.discrete_curvature(xy), 0.0, atol=1e-9)
    assert M.path_length(xy) == pytest.approx(5.0)
    assert M.count_cusps(xy) == 0


def test_reversal_is_one_cusp_and_a_right_angle_is_none():
    there_and_back = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.1]])
    assert M.count_cusps(M.densify(there_and_back)) == 1
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert M.count_cusps(M.densify(corner)) == 0
    zigzag = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.2], [1.0, 0.4]])
    assert M.count_cusps(zigzag) == 2


def test_polyline_corner_curvature_is_large():
    corner = M.densify(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 0.05)
    # circle through (0.95, 0), (1, 0), (1, 0.05): radius 0.05/sqrt(2)
    assert np.abs(M.discrete_curvature(corner)).max() == pytest.approx(math.sqrt(2) / 0.05, rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=2, max_size=12),
    st.floats(0.01, 1.0),
)
def test_densify_keeps_vertices_and_bounds_gaps(points, spacing):
    xy = np.array(points)
    d = M.densify(xy, spacing)
    assert np.all(np.hypot(*np.diff(d, axis=0).T) <= spacing * (1 + 1e-9))
    assert M.path_length(d) == pytest.approx(M.path_length(xy), rel=1e-9, abs=1e-5)
    assert np.allclose(d[0], xy[0]) and np.allclose(d[-1], xy[-1])


def test_clearance_to_a_known_obstacle_square():
    obs = np.zeros((40, 40), dtype=bool)
    obs[20, 20] = True  # square [2.0, 2.1] x [2.0, 2.1] at res 0.1
    raster = MapRaster(obs, 0.1)
    field = M.ClearanceField(raster)
    pts = np.array([[2.05, 3.0], [1.0, 2.05], [1.5, 1.5], [2.05, 2.05], [0.05, 3.5]])
    expected = [0.9, 1.0, math.hypot(0.5, 0.5), 0.0, 0.05]  # last one: nearest is the map's outside
    assert np.allclose(field.distance(pts), expected, atol=1e-12)


def test_clearance_matches_shapely_on_random_obstacles():
    shapely = pytest.importorskip("shapely")
    from shapely.geometry import Point, box
    from shapely.ops import unary_union

    rng = np.random.default_rng(3)
    obs = rng.random((30, 25)) < 0.05
    raster = MapRaster(obs, 0.2, (-1.0, 2.0))
    x0, y0, x1, y1 = raster.extent
    rows, cols = np.nonzero(obs)
    squares = [box(x0 + c * 0.2, y0 + r * 0.2, x0 + (c + 1) * 0.2, y0 + (r + 1) * 0.2) for r, c in zip(rows, cols)]
    outside = box(x0 - 1, y0 - 1, x1 + 1, y1 + 1).difference(box(x0, y0, x1, y1))
    geom = unary_union(squares + [outside])
    pts = np.stack([rng.uniform(x0, x1, 300), rng.uniform(y0, y1, 300)], axis=1)
    want = np.array([geom.distance(Point(p)) for p in pts])
    assert np.allclose(M.ClearanceField(raster).distance(pts), want, atol=1e-9)
    del shapely


def test_allowed_raster_is_conservative_for_pixel_centres():
    rng = np.random.default_rng(5)
    obs = rng.random((40, 40)) < 0.03
    raster = MapRaster(obs, 0.1)
    allowed = raster.allowed(0.35)
    rows, cols = np.nonzero(allowed)
    d = M.ClearanceField(raster).distance(raster.pixel_centres(rows, cols))
    assert d.min() >= 0.35 - 1e-12


def test_path_metrics_flags_kappa_and_collisions():
    obs = np.zeros((80, 80), dtype=bool)
    obs[38:42, 38:42] = True  # block [3.8, 4.2]^2 in an 8 x 8 m map
    raster = MapRaster(obs, 0.1)
    allowed = raster.allowed(0.3)
    field = M.ClearanceField(raster)
    kw = dict(raster=raster, allowed=allowed, clearance=field, r_min_m=1.0, footprint_m=0.3)
    t = np.linspace(-math.pi / 2, math.pi / 2, 200)
    arc = np.stack([4.0 + 2.0 * np.cos(t), 4.0 + 2.0 * np.sin(t)], axis=1)  # radius 2 around the block
    m = M.path_metrics(arc, start=(*arc[0], 0.0), goal=(*arc[-1], math.pi), **kw)
    assert m.kappa_ok and m.collision_free and m.cusps == 0
    assert m.max_abs_kappa == pytest.approx(0.5, rel=1e-6)
    assert m.min_clearance_m == pytest.approx(2.0 - 0.2 * math.sqrt(2), abs=1e-3)  # nearest: the block's corner
    through = np.array([[1.0, 4.05], [7.0, 4.05]])
    m2 = M.path_metrics(through, start=(1.0, 4.05, 0.0), goal=(7.0, 4.05, 0.0), **kw)
    assert not m2.collision_free and m2.min_clearance_m == 0.0
    tight = np.stack([1.5 + 0.5 * np.cos(t), 1.5 + 0.5 * np.sin(t)], axis=1)
    assert not M.path_metrics(tight, start=(*tight[0], 0.0), goal=(*tight[-1], 0.0), **kw).kappa_ok


def test_chaikin_keeps_end_points_and_cuts_corners():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    c = chaikin(p, 2)
    assert np.allclose(c[0], p[0]) and np.allclose(c[-1], p[-1])
    assert len(c) == 12  # 3 points -> 2 ends + 2 cuts x 2 segments = 6 -> 2 + 2 x 5 = 12
    assert M.path_length(c) < M.path_length(p)


# --- scenarios --------------------------------------------------------------------------------


def test_synthetic_scenarios_load_deterministically_with_allowed_poses():
    a, _ = load_scenarios(data_dir=None)
    b, skipped = load_scenarios(data_dir=None)
    assert {s.name for s in a} >= {"open_field", "corridor", "parking_lot", "forest"}
    assert all(s.kind == "synthetic" for s in a)
    assert skipped  # the file names real-data scenarios; without data they are skipped, not errors
    for x, y in zip(a, b):
        assert np.array_equal(x.raster.obstacle, y.raster.obstacle)


def test_every_scenario_in_the_file_loads_with_real_data(shared_data):
    scenarios, skipped = load_scenarios(data_dir=shared_data)
    assert not skipped
    kinds = {s.kind for s in scenarios}
    assert kinds == {"synthetic", "ros", "movingai"}


def test_ros_map_classification_and_flip(tmp_path):
    import cv2

    img = np.array([[0, 254, 205], [254, 254, 254]], dtype=np.uint8)  # top row: occupied, free, unknown
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    r = load_ros_map(tmp_path / "m.yaml")
    assert r.resolution_m == 0.5 and r.origin == (1.0, -2.0)
    assert r.obstacle.tolist() == [[False, False, False], [True, False, True]]  # row 0 = bottom of the image


def test_movingai_loader_and_bad_pose(tmp_path):
    (tmp_path / "t.map").write_text("type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n.@T\r\nG.S\r\n")
    r = load_movingai(tmp_path / "t.map", 2.0)
    assert r.obstacle.tolist() == [[False, True, True], [False, False, False]]
    assert r.resolution_m == 2.0
    bad = SCENARIO_FILE.read_text().replace("start = [10.0, 20.0, 0.0]", "start = [0.05, 0.05, 0.0]", 1)
    (tmp_path / "s.toml").write_text(bad)
    with pytest.raises(ScenarioError, match="open_field.*start"):
        load_scenarios(tmp_path / "s.toml", None)


# --- report splicing --------------------------------------------------------------------------


def test_write_section_replaces_only_its_section(tmp_path):
    doc = tmp_path / "b.md"
    doc.write_text("# Benchmarks\n\n## Search\nkeep me\n\n## Peer comparison\nold table\n\n## Batch\nkeep too\n")
    write_section(doc, SECTION + "\n\nnew table\n")
    text = doc.read_text()
    assert "keep me" in text and "keep too" in text and "new table" in text and "old table" not in text
    assert text.index("## Search") < text.index("## Peer comparison") < text.index("## Batch")
    write_section(doc, SECTION + "\n\nnewer\n")
    assert doc.read_text().count("## Peer comparison") == 1
    fresh = tmp_path / "new.md"
    write_section(fresh, SECTION + "\n\nx\n")
    assert fresh.read_text().startswith("# Benchmarks\n\n## Peer comparison")


# --- the quick suite --------------------------------------------------------------------------


def test_quick_suite_has_a_row_per_installed_peer(tmp_path):
    doc = tmp_path / "benchmarks.md"
    doc.write_text("# Benchmarks\n\n## Other area\nuntouched\n")
    assert main(["--quick", "--out", str(doc), "--budgets", "0.1"]) == 0
    text = doc.read_text()
    assert "## Other area\nuntouched" in text
    peers = default_peers((0.1,))
    installed = [p.name for p in peers if p.available]
    assert any(p.startswith("pyastar2d") or p.startswith("hexpath") for p in installed)
    sections = re.split(r"^### ", text, flags=re.M)
    scenario_sections = [s for s in sections if s.startswith(("open_field", "corridor", "turtlebot3_world"))]
    assert len(scenario_sections) >= 2  # the synthetic ones always run
    for sec in scenario_sections:
        names = [line.split("|")[1].strip() for line in sec.splitlines() if line.startswith("| ") and "---" not in line]
        assert names[1:] == installed, sec[:200]  # header row first
    for p in peers:
        if not p.available:
            assert f"Not run: {p.name}" in text
    assert (tmp_path / "img" / "bench_paths.png").stat().st_size > 0
    assert (tmp_path / "img" / "bench_time_length.png").stat().st_size > 0


# --- peer adapters on one small scenario -------------------------------------------------------


@pytest.fixture(scope="module")
def corridor_problem():
    from tools.bench.peers import Problem

    scenarios, _ = load_scenarios(data_dir=None, quick=True)
    return Problem(next(s for s in scenarios if s.name == "corridor"))



def test_hexpath_plan_path_passes_the_independent_checks(corridor_problem):
    from tools.bench.peers import HexpathPlanPeer

    peer = HexpathPlanPeer()
    peer.prepare(corridor_problem)
    run = peer.run(corridor_problem, 0)
    assert run.found, run.extra.get("message")
    assert run.extra["certificate"]["ok"]
    m = corridor_problem.metrics(run)
    assert m.kappa_ok and m.collision_free and m.clearance_ok and m.cusps == 0
    assert m.start_error_m < 1e-6


def test_ompl_dubins_path_is_curvature_bounded_and_collision_free(corridor_problem):
    pytest.importorskip("ompl")
    from tools.bench.peers import OmplPeer

    run = OmplPeer("BITstar", 0.8).run(corridor_problem, 0)
    if not run.found:
        pytest.skip("BIT* found no path in 0.8 s on this (loaded) machine")
    m = corridor_problem.metrics(run)
    assert m.collision_free and m.kappa_ok and m.cusps == 0
    assert m.start_error_m < 1e-9 and m.goal_error_m < 1e-6


def test_pyastar2d_raw_path_breaks_the_curvature_limit(corridor_problem):
    pytest.importorskip("pyastar2d")
    from tools.bench.peers import PyAstarPeer

    peer = PyAstarPeer(0)
    peer.prepare(corridor_problem)
    run = peer.run(corridor_problem, 0)
    assert run.found
    m = corridor_problem.metrics(run)
    assert not m.kappa_ok  # 45/90 degree pixel corners
    assert m.max_abs_kappa > 10.0
