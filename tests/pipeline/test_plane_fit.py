"""pipeline.plane_fit: the RANSAC ground plane recovers known planes, agrees with open3d's
segment_plane, is reproducible, and refuses what has no plane."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.plane_fit import fit_plane_ransac


def _tilted_ground(rng: np.random.Generator, n_ground: int = 4000, n_clutter: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Points on z = 0.1 x - 0.05 y + 0.3 (+-1 cm noise) and clutter 0.3..2 m above it, with the
    plane's unit normal (pointing up)."""
    xy = rng.uniform(-20, 20, (n_ground + n_clutter, 2))
    z = 0.1 * xy[:, 0] - 0.05 * xy[:, 1] + 0.3
    z[:n_ground] += rng.normal(0, 0.01, n_ground)
    z[n_ground:] += rng.uniform(0.3, 2.0, n_clutter)
    normal = np.array([-0.1, 0.05, 1.0])
    return np.column_stack([xy, z]), normal / np.linalg.norm(normal)


def _angle(n1: np.ndarray, n2: np.ndarray) -> float:
    return float(np.arccos(min(1.0, abs(float(n1 @ n2)))))


def test_recovers_a_tilted_ground_under_clutter():
    pts, normal = _tilted_ground(np.random.default_rng(3))
    plane, inliers = fit_plane_ransac(pts, 0.05, 200)
    assert np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    assert _angle(plane[:3], normal) < 2e-3
    # the signed distance of a ground point is its noise: the offset is recovered too
    assert np.abs(pts[:4000] @ plane[:3] + plane[3]).max() < 0.05
    assert set(inliers.tolist()) == set(range(4000))  # every ground point, no clutter (>= 0.3 m up)


def test_agrees_with_open3d_segment_plane():
    o3d = pytest.importorskip("open3d")
    pts, _ = _tilted_ground(np.random.default_rng(4))
    plane, inliers = fit_plane_ransac(pts, 0.05, 200)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.utility.random.seed(0)
    ref, ref_inliers = pc.segment_plane(0.05, 3, 200)
    ref = np.asarray(ref, dtype=float)
    ref /= np.linalg.norm(ref[:3])
    assert _angle(plane[:3], ref[:3]) < 2e-3
    assert len(set(inliers.tolist()) ^ set(ref_inliers)) <= 0.01 * len(inliers)


def test_reproducible_and_seeded():
    pts, _ = _tilted_ground(np.random.default_rng(5))
    a = fit_plane_ransac(pts, 0.05, 50, seed=7)
    b = fit_plane_ransac(pts, 0.05, 50, seed=7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_no_plane_in_degenerate_input():
    line = np.column_stack([np.arange(10.0), 2 * np.arange(10.0), np.zeros(10)])
    assert fit_plane_ransac(line, 0.05, 100) is None  # every triple collinear
    assert fit_plane_ransac(np.zeros((2, 3)), 0.05, 100) is None
    assert fit_plane_ransac(np.ones((50, 3)), 0.05, 100) is None  # one repeated point
    with pytest.raises(ValueError):
        fit_plane_ransac(np.zeros((5, 2)), 0.05, 10)
    with pytest.raises(ValueError):
        fit_plane_ransac(np.zeros((5, 3)), 0.0, 10)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 60))
def test_inliers_are_exactly_the_points_near_the_plane(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.normal(0, 1, (n, 3))
    fit = fit_plane_ransac(pts, 0.2, 20, seed=seed)
    assert fit is not None  # random points in general position
    plane, inliers = fit
    assert np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    near = np.flatnonzero(np.abs(pts @ plane[:3] + plane[3]) <= 0.2)
    assert np.array_equal(inliers, near)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 8))
def test_candidate_triples_are_distinct_indices(seed, n):
    from pipeline.plane_fit import _distinct_triples

    t = _distinct_triples(np.random.default_rng(seed), n, 200)
    assert t.min() >= 0 and t.max() < n
    assert np.all((t[:, 0] != t[:, 1]) & (t[:, 0] != t[:, 2]) & (t[:, 1] != t[:, 2]))


def test_a_cloud_log_map_does_not_import_open3d():
    """The reason this module exists: open3d's import (~1 s, its plotly / dash stack) stays off
    the path from a cloud log to its obstacle map."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    code = (
        "import sys; from pipeline.mapping import build_map_from_log; "
        "md = build_map_from_log(sys.argv[1]); "
        "assert md.stats['ground_ransac'] == 1.0, md.stats; "
        "print('open3d' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(root / "sample_logs" / "warehouse.mcap")],
        cwd=root, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert out.stdout.strip() == "False"
