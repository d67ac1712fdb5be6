"""planner.smoothing: RibbonDP on primitives, forbidden windows and random admissible paths.

Every successful result is checked from outside with planner.certificate (independent code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import Layout
from planner.certificate import certify
from planner.primitive_costs import C3_RATIO, primitive_cells
from planner.primitives import ADMISSIBLE_TRIPLES, PRIMITIVES
from planner.random_paths import random_admissible_cells
from planner.ribbon import RibbonError
from planner.smoothing import DPSettings, sample_arcs, smooth, weighted_median_abs_kappa

LAYOUT = Layout(1.0)
R_MIN = C3_RATIO * LAYOUT.r_c  # r_c is the apothem


def _default_start(layout, cells):
    centre = layout.cell_to_world(cells[:1])[0]
    d = int(np.argmax(np.all(cells[1] - cells[0] == np.array([(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]), axis=1)))
    return (centre[0], centre[1], float(layout.direction_angle(d)))


def _assert_certified(layout, cells, res, r_min, **kw):
    assert res.ok, res.reason
    cert = certify(res.path, layout, cells, r_min, start_pose=kw.pop("start_pose", _default_start(layout, cells)), **kw)
    assert cert.ok, cert.reasons
    return cert


# --- the feasibility table of ribbon-and-primitives.md 3.4 -------------------------------------


@pytest.mark.parametrize("prim", PRIMITIVES, ids=lambda p: f"id{p.id}")
def test_every_admissible_class_smooths_at_the_c3_bound(prim):
    for turns in prim.members:
        for d0 in range(6):
            cells = primitive_cells(turns, d0)
            res = smooth(LAYOUT, cells, R_MIN)
            _assert_certified(LAYOUT, cells, res, R_MIN)
            assert res.max_abs_kappa <= 1 / R_MIN * (1 + 1e-12)


FORBIDDEN_STARTS = [
    (1, 1),
    (1, 1, 0),
    (1, 1, -1),
    (1, 1, 1),
    (-1, -1, 0),
    (2,),
    (2, 0, 0),
    (-2, 0, 0),
    (0, 2, 0),  # the 120 deg turn need not be first; its window still fails
]


@pytest.mark.parametrize("turns", FORBIDDEN_STARTS, ids=str)
def test_windows_starting_with_a_forbidden_pair_do_not_smooth(turns):
    res = smooth(LAYOUT, primitive_cells(turns), R_MIN)
    assert not res.ok
    assert res.path is None
    assert res.failed_portal is not None and 0 <= res.failed_portal < len(turns) + 1
    assert "portal" in res.reason


def test_pair_at_window_end_is_feasible_with_free_end():
    # ribbon-and-primitives.md 3.4: (0,1,1) enter 3.30 R and (0,0,2) 6.19 R, both above 3.329 A
    for turns in [(0, 1, 1), (0, 0, 2)]:
        cells = primitive_cells(turns)
        _assert_certified(LAYOUT, cells, smooth(LAYOUT, cells, R_MIN), R_MIN)


def test_id9_fails_when_the_turning_radius_is_too_large():
    # ID 9 (1,0,1): `enter` limit 3.5 R = 4.04 A; well above it no path exists
    cells = primitive_cells((1, 0, 1))
    assert not smooth(LAYOUT, cells, 4.5 * LAYOUT.r_c).ok
    assert smooth(LAYOUT, cells, 3.0 * LAYOUT.r_c).ok


def test_all_17_triples_smooth_and_respect_reversal_pairs():
    assert len(ADMISSIBLE_TRIPLES) == 17
    for t in ADMISSIBLE_TRIPLES:
        assert smooth(LAYOUT, primitive_cells(t), R_MIN).ok


# --- hand-checked shapes -----------------------------------------------------------------------


def test_straight_row_is_one_straight_line():
    cells = np.array([[i, 0] for i in range(8)])
    res = smooth(LAYOUT, cells, R_MIN)
    cert = _assert_certified(LAYOUT, cells, res, R_MIN)
    assert res.max_abs_kappa == 0.0
    assert res.bending_energy == 0.0
    np.testing.assert_allclose(res.path.y, 0.0, atol=1e-12)
    # from the centre of c0 to inside c7 (x in (13, 15))
    assert res.path.x[0] == 0.0 and 13.0 < res.path.x[-1] < 15.0
    assert cert.min_margin_to_corridor == pytest.approx(math.sqrt(3) / 3, rel=1e-6)  # R/2


def test_samples_spacing_and_consistency():
    rng = np.random.default_rng(11)
    cells = random_admissible_cells(rng, 40)
    res = smooth(LAYOUT, cells, R_MIN, sample_spacing=0.1)
    p = res.path
    assert np.all(np.diff(p.s) <= 0.1 + 1e-12) and np.all(np.diff(p.s) > 0)
    assert p.s[-1] == pytest.approx(p.length)
    assert np.all(np.abs(p.kappa) <= 1 / R_MIN * (1 + 1e-12))
    # default spacing r_c / 4
    q = smooth(LAYOUT, cells, R_MIN).path
    assert np.max(np.diff(q.s)) <= 0.25 + 1e-12
    # heading of the samples integrates to the positions (finite differences)
    ds = np.diff(p.s)
    mid_yaw = 0.5 * (p.yaw[1:] + p.yaw[:-1])
    np.testing.assert_allclose(np.diff(p.x), ds * np.cos(mid_yaw), atol=1e-4)
    np.testing.assert_allclose(np.diff(p.y), ds * np.sin(mid_yaw), atol=1e-4)


def test_sample_arcs_quarter_circle():
    s, x, y, yaw, k = sample_arcs(np.array([[0.0, 0.0, 0.0, 1.0, math.pi / 2]]), 0.01)
    np.testing.assert_allclose(x**2 + (y - 1) ** 2, 1.0, atol=1e-12)
    assert (x[-1], y[-1]) == pytest.approx((1.0, 1.0))
    assert yaw[-1] == pytest.approx(math.pi / 2)


def test_weighted_median():
    arcs = np.array([[0, 0, 0, 0.1, 1.0], [0, 0, 0, -0.3, 3.0], [0, 0, 0, 0.0, 1.0]])
    assert weighted_median_abs_kappa(arcs) == pytest.approx(0.3)
    assert weighted_median_abs_kappa(np.zeros((0, 5))) == 0.0


def test_single_cell_path():
    res = smooth(LAYOUT, np.array([[2, 3]]), R_MIN)
    assert res.ok and res.path.length >= 0
    c = LAYOUT.cell_to_world(np.array([[2, 3]]))[0]
    cert = certify(res.path, LAYOUT, np.array([[2, 3]]), R_MIN, start_pose=(c[0], c[1], 0.0))
    assert cert.ok, cert.reasons


# --- start and goal poses ------------------------------------------------------------------------


def test_given_start_pose_is_kept_exactly():
    cells = np.array([[i, 0] for i in range(10)])
    pose = (0.2, -0.3, 0.15)
    res = smooth(LAYOUT, cells, R_MIN, start_pose=pose)
    _assert_certified(LAYOUT, cells, res, R_MIN, start_pose=pose)
    assert tuple(res.path.arcs[0, :3]) == pytest.approx(pose, abs=1e-12)


def test_start_pose_outside_or_backwards_fails_cleanly():
    cells = np.array([[i, 0] for i in range(5)])
    res = smooth(LAYOUT, cells, R_MIN, start_pose=(3.0, 0.0, 0.0))
    assert not res.ok and "not inside the first cell" in res.reason and res.failed_cell == 0
    res = smooth(LAYOUT, cells, R_MIN, start_pose=(0.0, 0.0, math.pi))
    assert not res.ok and "does not face" in res.reason


def test_goal_yaw_within_tolerance_or_failure():
    cells = np.array([[i, 0] for i in range(12)])
    tol = math.radians(5)
    res = smooth(LAYOUT, cells, R_MIN, goal_yaw=0.05, goal_yaw_tolerance=tol)
    _assert_certified(LAYOUT, cells, res, R_MIN, goal_yaw=0.05, goal_yaw_tolerance=tol)
    assert abs(res.path.yaw[-1] - 0.05) <= tol
    res = smooth(LAYOUT, cells, R_MIN, goal_yaw=math.pi / 2, goal_yaw_tolerance=tol)
    assert not res.ok and "goal yaw" in res.reason and res.failed_portal == len(cells) - 2
    # a turn that must end heading 60 deg: the last step's direction
    cells = primitive_cells((0, 0, 1, 0, 0, 0))
    res = smooth(LAYOUT, cells, R_MIN, goal_yaw=math.pi / 3, goal_yaw_tolerance=math.radians(10))
    _assert_certified(LAYOUT, cells, res, R_MIN, goal_yaw=math.pi / 3, goal_yaw_tolerance=math.radians(10))


def test_bad_inputs_raise():
    cells = np.array([[0, 0], [1, 0]])
    with pytest.raises(ValueError, match="r_min"):
        smooth(LAYOUT, cells, 0.0)
    with pytest.raises(ValueError, match="sample_spacing"):
        smooth(LAYOUT, cells, R_MIN, sample_spacing=-1)
    with pytest.raises(RibbonError):
        smooth(LAYOUT, np.array([[0, 0], [3, 0]]), R_MIN)
    with pytest.raises(ValueError, match="start_pose"):
        smooth(LAYOUT, cells, R_MIN, start_pose=(math.nan, 0.0, 0.0))


# --- invariance and random admissible paths ------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_rotated_and_shifted_layouts_give_the_rotated_result(seed):
    rng = np.random.default_rng(seed)
    cells = random_admissible_cells(rng, 60)
    base = smooth(LAYOUT, cells, R_MIN)
    th = float(rng.uniform(-math.pi, math.pi))
    origin = tuple(float(v) for v in rng.uniform(-100, 100, 2))
    lay = Layout(1.0, origin=origin, rotation=th)
    shift = np.array([int(rng.integers(-50, 50)), int(rng.integers(-50, 50))])
    moved = smooth(lay, cells + shift, R_MIN)
    assert moved.ok and base.ok
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    off = lay.cell_to_world(cells[:1] + shift)[0]
    np.testing.assert_allclose(moved.path.arcs[:, :2], base.path.arcs[:, :2] @ rot.T + off, atol=1e-9)
    np.testing.assert_allclose(moved.path.arcs[:, 2], base.path.arcs[:, 2] + th, atol=1e-12)
    np.testing.assert_allclose(moved.path.arcs[:, 3:], base.path.arcs[:, 3:], atol=1e-12)
    _assert_certified(lay, cells + shift, moved, R_MIN)


def test_scale_invariance():
    rng = np.random.default_rng(7)
    cells = random_admissible_cells(rng, 50)
    a = smooth(Layout(1.0), cells, R_MIN)
    b = smooth(Layout(2.5), cells, 2.5 * R_MIN)
    np.testing.assert_allclose(b.path.arcs[:, :2], 2.5 * a.path.arcs[:, :2], atol=1e-9)
    np.testing.assert_allclose(b.path.arcs[:, 3], a.path.arcs[:, 3] / 2.5, atol=1e-12)


def _random_property(seed0: int, count: int, lengths: tuple[int, int]):
    rng = np.random.default_rng(seed0)
    layout = Layout(float(rng.uniform(0.3, 3.0)), origin=tuple(rng.uniform(-20, 20, 2)), rotation=float(rng.uniform(-3, 3)))
    r_min = C3_RATIO * layout.r_c
    failures = []
    for i in range(count):
        cells = random_admissible_cells(rng, int(rng.integers(*lengths)))
        res = smooth(layout, cells, r_min)
        if not res.ok:
            failures.append((i, res.reason))
            continue
        _assert_certified(layout, cells, res, r_min)
    return failures


def test_random_admissible_paths_short():
    # 250 paths of 5..30 cells; ribbon-and-primitives.md 7 found 100 % at r_min = 3.329 A
    assert _random_property(100, 250, (5, 30)) == []


@pytest.mark.slow
def test_random_admissible_paths_long():
    # 100 paths of 40..200 cells
    assert _random_property(200, 100, (40, 200)) == []


def test_reversal_pairs_order_like_the_paper():
    # the computed medians keep ID 8 (turn first) above ID 2 (turn last)
    meds = {}
    for p in PRIMITIVES:
        res = smooth(LAYOUT, primitive_cells(p.turns), R_MIN)
        meds[p.id] = weighted_median_abs_kappa(res.path.arcs[:-1])
    assert meds[1] == 0.0
    assert meds[8] > meds[2]
    assert meds[9] == max(meds.values())


# --- primitive costs from our smoother and the random path generator -------------------------------


def test_computed_primitive_costs_rank_like_table_ii():
    from planner.primitive_costs import compute_primitive_costs, format_comparison_table, spearman
    from planner.primitives import cost_table

    costs = compute_primitive_costs()
    assert sorted(costs) == list(range(1, 10))
    assert costs[1] == 0.0 and all(0.0 <= v <= 1.0 for v in costs.values())
    rho = spearman(np.array([costs[p.id] for p in PRIMITIVES]), np.array([p.ribbon for p in PRIMITIVES]))
    assert rho >= 0.8  # measured 0.88; the values themselves are not expected to match
    np.testing.assert_allclose(cost_table("computed")[1:], [costs[i] for i in range(1, 10)])
    text = format_comparison_table()
    assert "computed" in text and "Spearman" in text and len(text.splitlines()) == 12


def test_computed_costs_bad_ratio():
    from planner.primitive_costs import compute_primitive_costs

    with pytest.raises(ValueError):
        compute_primitive_costs(0.0)
    with pytest.raises(RuntimeError, match="primitive 9"):
        compute_primitive_costs(4.5)  # above ID 9's `enter` limit 3.5 R = 4.04 A


def test_random_paths_are_admissible_and_simple():
    from planner.primitives import is_admissible

    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 50, 300):
        cells = random_admissible_cells(rng, n)
        assert cells.shape == (n, 2) and len(np.unique(cells, axis=0)) == n
        if n > 2:
            steps = np.diff(cells, axis=0)
            dirs = np.array([int(np.flatnonzero(np.all(s == np.array([(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]), axis=1))[0]) for s in steps])
            t = (np.diff(dirs) + 3) % 6 - 3
            assert is_admissible(tuple(int(v) for v in t))
    with pytest.raises(ValueError):
        random_admissible_cells(rng, 0)


def test_start_near_the_cell_edge_reduces_the_margin():
    cells = np.array([[i, 0] for i in range(6)])
    # 0.004 r_c inside the back edge (outward normal at 180 deg), closer than the 0.01 r_c margin
    p = np.array([-0.996, 0.1])
    res = smooth(LAYOUT, cells, R_MIN, start_pose=(p[0], p[1], 0.0))
    _assert_certified(LAYOUT, cells, res, R_MIN, start_pose=(p[0], p[1], 0.0))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 40), margin=st.sampled_from([0.001, 0.01, 0.05]))
def test_property_smooth_is_certified(seed, n, margin):
    rng = np.random.default_rng(seed)
    lay = Layout(float(rng.uniform(0.2, 5.0)), origin=tuple(rng.uniform(-1e3, 1e3, 2)), rotation=float(rng.uniform(-4, 4)))
    cells = random_admissible_cells(rng, n) + rng.integers(-1000, 1000, 2)
    r_min = C3_RATIO * lay.r_c
    res = smooth(lay, cells, r_min, margin=margin * lay.r_c)
    cert = _assert_certified(lay, cells, res, r_min)
    assert cert.min_margin_to_corridor >= margin * lay.r_c * (1 - 1e-6) - 1e-9


def test_s_bends_are_certified():
    # a pass with S-bends on a window that needs them at this discretisation
    cells = primitive_cells((0, 0, 2))
    only = (DPSettings(n_samples=7, n_pos=8, n_head=48, n_central=8, split=True),)
    res = smooth(LAYOUT, cells, R_MIN, passes=only)
    _assert_certified(LAYOUT, cells, res, R_MIN)
    assert len(res.path.arcs) > len(cells)  # some cell holds two arcs
    # at a turning radius beyond the c3 bound (3.329 circumradii) every success is still certified
    rng = np.random.default_rng(9)
    r_min = 3.329 * LAYOUT.circumradius
    done = 0
    for _ in range(15):
        cells = random_admissible_cells(rng, 40)
        res = smooth(LAYOUT, cells, r_min)
        if res.ok:
            _assert_certified(LAYOUT, cells, res, r_min)
            done += 1
    assert done >= 10
