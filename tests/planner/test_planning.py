"""planner.planning.plan: search -> smooth -> certify, the re-search fallback, E1 of the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.planning as planning
from hexgrid import CellState, Hex, HexGrid, Layout
from planner.certificate import certify
from planner.planning import plan
from planner.primitive_costs import C3_RATIO, primitive_cells
from planner.results import Certificate, Pose, Status
from planner.smoothing import SmoothResult, smooth

R_MIN = C3_RATIO  # r_c = 1 (apothem)


def _open_grid(size: int = 40, layout: Layout | None = None, q0: int | None = None, r0: int | None = None) -> HexGrid:
    lay = layout or Layout(1.0)
    return HexGrid(lay, -size // 2 if q0 is None else q0, -size // 2 if r0 is None else r0, np.zeros((size, size), np.uint8))


def _random_grid(rng: np.random.Generator, size: int = 40) -> HexGrid:
    density = rng.uniform(0.15, 0.35)
    states = (rng.random((size, size)) < density).astype(np.uint8)
    lay = Layout(float(rng.uniform(0.5, 2.0)), origin=tuple(rng.uniform(-10, 10, 2)), rotation=float(rng.uniform(-3, 3)))
    return HexGrid(lay, 0, 0, states)


class PointObstacles:
    """Stand-in for hexgrid.Obstacles: distance to the nearest of some points."""

    def __init__(self, pts):
        self.pts = np.asarray(pts, dtype=float)

    def distance(self, xy):
        return np.min(np.linalg.norm(xy[:, None, :] - self.pts[None, :, :], axis=2), axis=1)


def test_open_map_straight_goal():
    g = _open_grid()
    res = plan(g, (0, 0), (10, 0), r_min=R_MIN)
    assert res.status is Status.OK and res.ok
    assert res.certificate.ok and res.certificate.max_abs_kappa == 0.0
    assert res.research_attempts == 0
    assert set(res.timing) >= {"search", "smooth", "certify", "total"}
    assert res.start == planning.Endpoint((0, 0), None, None)
    np.testing.assert_array_equal(res.search.path.cells[-1], [10, 0])
    assert res.smooth.x[0] == 0.0 and res.smooth.y[0] == 0.0


def test_world_poses_and_yaw():
    lay = Layout(0.8, origin=(5.0, -3.0), rotation=0.3)
    g = _open_grid(layout=lay)
    start = lay.cell_to_world(np.array([[-3, 1]]))[0] + [0.1, -0.05]
    goal = lay.cell_to_world(np.array([[8, -4]]))[0]
    yaw = lay.rotation + 0.1  # nearest hex direction 0
    res = plan(g, Pose(start[0], start[1], yaw), Pose(goal[0], goal[1]), r_min=R_MIN * lay.r_c)
    assert res.ok, res.message
    assert res.start.cell == (-3, 1) and res.start.direction == 0 and res.goal.cell == (8, -4)
    assert tuple(res.smooth.arcs[0, :3]) == pytest.approx((start[0], start[1], yaw), abs=1e-12)
    assert res.certificate.start_yaw_error <= 1e-9


def test_goal_yaw_is_honoured():
    g = _open_grid()
    res = plan(g, (0, 0), (8, 4), r_min=R_MIN, start_yaw=0.0, goal_yaw=math.pi / 3)
    assert res.ok, res.message
    assert res.goal.direction == 1
    assert abs(res.smooth.yaw[-1] - math.pi / 3) <= math.radians(10)
    assert res.certificate.goal_yaw_error <= math.radians(10)


def test_search_failures_pass_through():
    states = np.zeros((20, 20), np.uint8)
    states[5, 5] = CellState.OCCUPIED
    g = HexGrid(Layout(1.0), 0, 0, states)
    assert plan(g, (5, 5), (10, 10), r_min=R_MIN).status is Status.START_OCCUPIED
    assert plan(g, (1, 1), (5, 5), r_min=R_MIN).status is Status.GOAL_OCCUPIED
    assert plan(g, (1, 1), (50, 5), r_min=R_MIN).status is Status.GOAL_OUTSIDE_MAP
    walled = states.copy()
    walled[:, 12] = CellState.OCCUPIED
    res = plan(HexGrid(Layout(1.0), 0, 0, walled), (2, 2), (15, 5), r_min=R_MIN)
    assert res.status is Status.NO_VALID_PATH and res.smooth is None and res.certificate is None


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"r_min": 0.0}, "r_min"),
        ({"r_min": math.nan}, "r_min"),
        ({"r_min": "5"}, "r_min"),  # not a number: a result, not a ValueError from float()
        ({"r_min": None}, "r_min"),
        ({"r_min": True}, "r_min"),
        ({"r_min": R_MIN, "sample_spacing": -1.0}, "sample_spacing"),
        ({"r_min": R_MIN, "max_research": -1}, "max_research"),
        ({"r_min": R_MIN, "start_yaw": math.inf}, "start_yaw"),
        ({"r_min": R_MIN, "goal_yaw": "north"}, "goal_yaw"),  # not a TypeError from math.isfinite
        ({"r_min": R_MIN, "sample_spacing": "fine"}, "sample_spacing"),
        ({"r_min": R_MIN, "max_research": True}, "max_research"),
    ],
)
def test_invalid_input(kwargs, needle):
    res = plan(_open_grid(), (0, 0), (5, 0), **kwargs)
    assert res.status is Status.INVALID_INPUT and needle in res.message


def test_invalid_endpoints_and_grid():
    assert plan(_open_grid(), (0.5, 0), (5, 0), r_min=R_MIN).status is Status.INVALID_INPUT
    assert plan(_open_grid(), (0, 0), "x", r_min=R_MIN).status is Status.INVALID_INPUT
    assert plan("grid", (0, 0), (1, 0), r_min=R_MIN).status is Status.INVALID_INPUT
    assert plan(_open_grid(), Pose("0", 0.0, None), (5, 0), r_min=R_MIN).status is Status.INVALID_INPUT
    assert plan(_open_grid(), Pose(0.0, 0.0, "east"), (5, 0), r_min=R_MIN).status is Status.INVALID_INPUT
    assert plan(_open_grid(), Hex(0, 0), Hex(3, 0), r_min=R_MIN).ok


def test_smoother_failure_forbids_the_window_and_searches_again(monkeypatch):
    calls = []
    real_search = planning.search

    def spy_search(*args, **kwargs):
        calls.append([np.array(w) for w in kwargs["forbidden"]])
        return real_search(*args, **kwargs)

    fails = {"n": 0}
    real_smooth = planning.smooth

    def flaky_smooth(layout, cells, r_min, **kw):
        if fails["n"] == 0:
            fails["n"] += 1
            return SmoothResult(ok=False, path=None, reason="test failure", failed_cell=5, failed_portal=5)
        return real_smooth(layout, cells, r_min, **kw)

    monkeypatch.setattr(planning, "search", spy_search)
    monkeypatch.setattr(planning, "smooth", flaky_smooth)
    res = plan(_open_grid(), (0, 0), (12, 0), r_min=R_MIN)
    assert res.ok and res.research_attempts == 1
    assert len(calls) == 2 and calls[0] == []
    # the window of 4 cells ending at cell 6 (the first cell not reached) of the first path
    np.testing.assert_array_equal(calls[1][0], [[3, 0], [4, 0], [5, 0], [6, 0]])
    assert not np.array_equal(res.search.path.cells[:7], np.array([[i, 0] for i in range(7)]))


def test_start_window_is_short(monkeypatch):
    seen = []
    real_search = planning.search

    def spy_search(*args, **kwargs):
        seen.append([np.array(w) for w in kwargs["forbidden"]])
        return real_search(*args, **kwargs)

    monkeypatch.setattr(planning, "search", spy_search)
    monkeypatch.setattr(
        planning, "smooth", lambda *a, **k: SmoothResult(ok=False, path=None, reason="x", failed_cell=0, failed_portal=0)
    )
    res = plan(_open_grid(), (0, 0), (6, 0), r_min=R_MIN, max_research=2)
    assert res.status is Status.SMOOTHING_FAILED and "x" in res.message
    assert res.research_attempts == 2 and len(seen) == 3
    np.testing.assert_array_equal(seen[1][0], [[0, 0], [1, 0]])  # begins at the start


def test_a_failed_certificate_is_never_ok(monkeypatch):
    def failing(*a, **k):
        return Certificate(False, 0.0, 1.0, -1.0, None, None, 0.0, 0.0, None, True, None, 1.0, ("forced",))

    monkeypatch.setattr(planning, "certify", failing)
    res = plan(_open_grid(), (0, 0), (6, 0), r_min=R_MIN)
    assert res.status is Status.SMOOTHING_FAILED and not res.ok and "forced" in res.message
    assert res.certificate is not None and not res.certificate.ok


def test_obstacle_clearance_in_the_certificate():
    g = _open_grid()
    obs = PointObstacles([[6.0, 3.0]])
    res = plan(g, (0, 0), (8, 0), r_min=R_MIN, obstacles=obs, footprint_radius=1.0)
    assert res.ok and res.certificate.min_clearance == pytest.approx(3.0, abs=1e-6)
    res = plan(g, (0, 0), (8, 0), r_min=R_MIN, obstacles=obs, footprint_radius=3.5)
    assert res.status is Status.SMOOTHING_FAILED and "clearance" in res.message


def test_computed_cost_table_and_trace():
    res = plan(_open_grid(), (0, 0), (9, -6), r_min=R_MIN, cost_table="computed", trace=True)
    assert res.ok and res.search.trace is not None


def _plans_on_random_maps(seed: int, count: int):
    rng = np.random.default_rng(seed)
    tally = {}
    for _ in range(count):
        g = _random_grid(rng)
        free = g.cells(CellState.FREE)
        a, b = free[rng.choice(len(free), 2, replace=False)]
        res = plan(g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), r_min=R_MIN * g.layout.r_c)
        tally[res.status] = tally.get(res.status, 0) + 1
        if res.ok:
            assert res.certificate.ok
            # re-check from scratch: the returned path is certified against its own grid path
            cert = certify(
                res.smooth, g.layout, res.search.path.cells, R_MIN * g.layout.r_c,
                start_pose=tuple(g.layout.cell_to_world(res.search.path.cells[:1])[0]) + (None,),
            )  # fmt: skip
            assert cert.ok, cert.reasons
        else:
            assert res.smooth is None or not res.certificate.ok
    return tally


def test_random_maps_smooth_or_fall_back():
    tally = _plans_on_random_maps(0, 60)
    assert set(tally) <= {Status.OK, Status.NO_VALID_PATH}
    assert tally[Status.OK] >= 40


@pytest.mark.slow
def test_random_maps_smooth_or_fall_back_many():
    tally = _plans_on_random_maps(1, 150)
    assert set(tally) <= {Status.OK, Status.NO_VALID_PATH}


# --- E1 of the paper: open map, goals at 0..60 deg ------------------------------------------------


def _e1(deg: float, distance: float = 30.0):
    g = _open_grid(90)
    a = math.radians(deg)
    res = plan(g, Pose(0.0, 0.0), Pose(distance * math.cos(a), distance * math.sin(a)), r_min=R_MIN, start_yaw=a)
    n = np.array([-math.sin(a), math.cos(a)])
    lateral = float(np.max(np.abs(np.stack([res.smooth.x, res.smooth.y], axis=1) @ n))) if res.ok else math.inf
    return res, lateral


@pytest.mark.parametrize("deg", range(0, 61, 5))
def test_e1_open_map_every_angle_is_certified(deg):
    res, lateral = _e1(deg)
    assert res.ok, res.message
    assert res.certificate.ok
    # the grid path is the search's optimum: straight along the axis, then the 30 deg zig-zag
    # (the paper's Fig. 4 text), so the deviation is bounded by that shape, not by r_c
    assert lateral <= 0.2 * 30.0


@pytest.mark.parametrize("deg", [0, 60])
def test_e1_axis_aligned_goals_are_straight(deg):
    res, lateral = _e1(deg)
    assert res.certificate.max_abs_kappa <= 0.02 / R_MIN
    assert lateral <= 1.0


@pytest.mark.parametrize("d0", range(6))
def test_e1_zigzag_with_a_proper_start_is_straight(d0):
    # the smoother's half of E1: the 30 deg zig-zag contains a straight strip 1 r_c wide; started
    # on its middle line with its heading, the path is that straight line (the paper: primitive 6
    # "would cost 0 with a proper start heading")
    lay = Layout(1.0, rotation=0.25)
    cells = primitive_cells((1, -1) * 6, d0)
    a = lay.rotation + math.radians(60 * d0 + 30)
    shift = 0.5 * np.array([math.cos(a - math.pi / 2), math.sin(a - math.pi / 2)])
    p0 = lay.cell_to_world(cells[:1])[0] + shift
    res = smooth(lay, cells, R_MIN, start_pose=(p0[0], p0[1], a))
    cert = certify(res.path, lay, cells, R_MIN, start_pose=(p0[0], p0[1], a))
    assert cert.ok, cert.reasons
    n = np.array([-math.sin(a), math.cos(a)])
    lateral = np.max(np.abs((np.stack([res.path.x, res.path.y], axis=1) - p0) @ n))
    assert res.max_abs_kappa <= 0.02 / R_MIN
    assert lateral <= 1e-9
    assert cert.min_margin_to_corridor == pytest.approx(0.5, rel=1e-6)


def test_unconstrained_model_forbids_single_cells(monkeypatch):
    seen = []
    real_search = planning.search

    def spy_search(*args, **kwargs):
        seen.append([np.array(w) for w in kwargs["forbidden"]])
        return real_search(*args, **kwargs)

    real_smooth = planning.smooth
    state = {"n": 0}

    def once(layout, cells, r_min, **kw):
        state["n"] += 1
        if state["n"] == 1:
            return SmoothResult(ok=False, path=None, reason="x", failed_cell=2, failed_portal=2)
        return real_smooth(layout, cells, r_min, **kw)

    monkeypatch.setattr(planning, "search", spy_search)
    monkeypatch.setattr(planning, "smooth", once)
    res = plan(_open_grid(), (0, 0), (8, 0), r_min=R_MIN, model="unconstrained")
    assert res.research_attempts == 1 and len(seen[1][0]) == 1
