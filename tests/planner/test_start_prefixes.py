"""planner.start_prefixes and plan() from an exact start pose (issues #4 and #10).

Oracles: the unpruned enumeration of every admissible start prefix (each smoothed on its own), a
brute-force Dijkstra over (start prefix, automaton state) then lifted states with the undrivable
prefixes removed (the exactness of the constrained search), and the certificate.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from hexgrid import DIRECTIONS, CellState, HexGrid, Layout
from planner.certificate import certify
from planner.derived_model import auto_model
from planner.motion_model import c3_model
from planner.planning import NO_DRIVABLE_START, plan
from planner.primitive_costs import C3_RATIO
from planner.results import Pose, Status
from planner.search import search
from planner.smoothing import smooth
from planner.start_prefixes import blocked_prefix_length, start_prefixes, start_variants


def _open_grid(size: int = 24, r_c: float = 1.0, occupied=(), states: np.ndarray | None = None) -> HexGrid:
    """A free size x size map with cell (0, 0) in the middle, but for the ``occupied`` (q, r)."""
    st = np.zeros((size, size), np.uint8) if states is None else states.astype(np.uint8)
    for q, r in occupied:
        st[r + size // 2, q + size // 2] = CellState.OCCUPIED
    return HexGrid(Layout(r_c), -size // 2, -size // 2, st)


def _pose_in(grid: HexGrid, cell, rng: np.random.Generator) -> tuple[float, float, float]:
    centre = grid.layout.cell_to_world(np.array([cell]))[0]
    ang, rad = rng.uniform(0, 2 * math.pi), 0.8 * grid.layout.r_c * math.sqrt(rng.uniform())
    yaw = float(rng.uniform(-math.pi, math.pi))
    return float(centre[0] + rad * math.cos(ang)), float(centre[1] + rad * math.sin(ang)), yaw


def _all_prefixes(grid: HexGrid, start, model, a0):
    """Every admissible start prefix of 2..history_cells free cells (no pruning): (cells, state)."""
    out = []

    def walk(cells, a):
        if len(cells) >= 2:
            out.append((tuple(cells), a))
        if len(cells) == model.history_cells:
            return
        for d in range(6):
            b = int(model.next_state[a, d])
            nxt = (cells[-1][0] + int(DIRECTIONS[d, 0]), cells[-1][1] + int(DIRECTIONS[d, 1]))
            if b < 0 or nxt in cells or grid.state(np.array([nxt]))[0] != CellState.FREE:
                continue
            walk([*cells, nxt], b)

    walk([tuple(start)], a0)
    return out


def _undrivable(grid, prefixes, r_min, pose):
    """The prefixes (tuples) that neither the plain cells nor a start-corner variant can drive."""
    bad = set()
    for cells, _ in prefixes:
        n, _ = blocked_prefix_length(grid, np.array(cells), r_min, pose)
        if n is not None:
            bad.add(cells)
    return bad


# --- the smoother from an exact pose ------------------------------------------------------------


def test_start_near_the_exit_edge_heading_off_its_normal_is_smoothed():
    # one end of the first portal lies behind the start (the old smoother gave up: "does not face")
    lay = Layout(1.0)
    cells = np.array([[0, 0], [1, 0], [2, 0], [3, 0]])
    pose = (0.75, 0.3, math.radians(40.0))
    u = np.array([math.cos(pose[2]), math.sin(pose[2])])
    corners = lay.corners(cells[:1])[0]
    assert (corners[5] - pose[:2]) @ u < 0 < (corners[0] - pose[:2]) @ u  # right end behind, left ahead
    res = smooth(lay, cells, 1.0, start_pose=pose)
    assert res.ok, res.reason
    cert = certify(res.path, lay, cells, 1.0, start_pose=pose)
    assert cert.ok, cert.reasons


def test_start_heading_away_from_the_portal_still_fails_cleanly():
    lay = Layout(1.0)
    res = smooth(lay, np.array([[0, 0], [1, 0], [2, 0]]), 1.0, start_pose=(0.3, 0.0, math.radians(150.0)))
    assert not res.ok and "does not face" in res.reason and res.failed_portal == 0


# --- the vertex-pointing pose (the warehouse example of the issue) ------------------------------


def test_vertex_pointing_pose_plans_a_certified_path():
    # warehouse sample at grid.r_c = 0.75, r_min = 5: start offset (0.21, 0.48) m, yaw 0; the
    # heading ray leaves the cell 0.05 m from the vertex shared with the direction-0 neighbour.
    # Here at rho = 7 (shipped table): the same offset in units of r_c.
    r_min, r_c = 5.0, 5.0 / 7.0
    g = _open_grid(40, r_c)
    off = np.array([0.2145, 0.4802]) / 0.75 * r_c
    start = Pose(float(off[0]), float(off[1]), 0.0)
    goal = g.layout.cell_to_world(np.array([[14, 6]]))[0]
    res = plan(g, start, Pose(float(goal[0]), float(goal[1]), None), r_min=r_min, model="auto")
    assert res.ok, res.message
    assert res.research_attempts == 0
    assert (res.smooth.x[0], res.smooth.y[0], res.smooth.yaw[0]) == pytest.approx((start.x, start.y, 0.0), abs=1e-9)
    assert res.certificate.ok and res.certificate.max_abs_kappa <= 1 / r_min * (1 + 1e-9)
    assert "start_prefixes" in res.timing
    # the pose cannot enter (1, 0) directly (it would have to pass below the shared vertex) nor
    # drive on into row 1 from (0, 1): the path clips the start-corner cell (0, 1) on its way
    # to (1, 0), and the certificate covers the cells it lists
    cells = res.search.path.cells
    assert cells[:3].tolist() == [[0, 0], [0, 1], [1, 0]] and res.search.path.turns[0] == -2
    cert = certify(res.smooth, g.layout, cells, r_min, start_pose=(start.x, start.y, 0.0))
    assert cert.ok, cert.reasons


def test_no_drivable_start_is_a_specific_failure():
    # at the cell centre heading 11.6 deg: the cells ahead (0) and right (5) are occupied and the
    # left one (1) is 48 deg off, too far to turn into at r_min = 3.329 r_c
    g = _open_grid(occupied=[(1, 0), (1, -1)])
    assert g.state(np.array([[1, 0], [1, -1], [0, 1]])).tolist() == [1, 1, 0]
    res = plan(g, (0, 0), (-6, 3), r_min=C3_RATIO, start_yaw=math.radians(11.6))
    assert res.status is Status.SMOOTHING_FAILED and res.message.startswith(NO_DRIVABLE_START)
    assert "no first step" in res.message and res.research_attempts == 0
    # the same start without a yaw (heading along the first step) plans
    assert plan(g, (0, 0), (-6, 3), r_min=C3_RATIO).ok


def test_start_equal_to_goal_with_a_yaw():
    res = plan(_open_grid(), Pose(0.2, 0.1, 2.0), (0, 0), r_min=C3_RATIO)
    assert res.ok and len(res.search.path.cells) == 1


# --- the filter against brute force -------------------------------------------------------------


@pytest.mark.parametrize("rho", [C3_RATIO, 5.0, 7.0])
def test_filter_matches_the_unpruned_enumeration(rho):
    model = auto_model(rho)
    g = _open_grid()
    rng = np.random.default_rng(int(rho * 10))
    for _ in range(4 if rho > 6 else 8):
        pose = _pose_in(g, (0, 0), rng)
        d0 = int(g.layout.nearest_direction(pose[2]))
        a0 = model.start_state_with_heading(d0)
        pre = start_prefixes(g, (0, 0), pose, model, a0, rho)
        prefixes = _all_prefixes(g, (0, 0), model, a0)
        bad = _undrivable(g, prefixes, rho, pose)
        forbidden = {tuple(map(tuple, f.tolist())) for f in pre.forbidden + pre.shared}
        # every forbidden prefix is undrivable, and so is every extension of it (monotone)
        assert forbidden <= bad
        for cells, _ in prefixes:
            if any(cells[: len(f)] == f for f in forbidden):
                assert cells in bad
        # every undrivable prefix extends a forbidden one: the filter misses none
        for cells in bad:
            assert any(cells[: len(f)] == f for f in forbidden), cells
        assert pre.drivable == len(prefixes) - len(bad)


def _oracle_cost(grid, start, goal, model, a0, bad, w_n=1.0, w_kappa=5.0):
    """Minimum cost of an admissible path whose start prefixes are all drivable: Dijkstra over
    (prefix, state) while the prefix is shorter than the history, then over (cell, state)."""
    H = model.history_cells
    pq = [(0.0, 0, ("p", (tuple(start),), a0))]
    seen = set()
    k = 0
    while pq:
        g, _, node = heapq.heappop(pq)
        if node in seen:
            continue
        seen.add(node)
        kind, where, a = node
        cell = where[-1] if kind == "p" else where
        if cell == tuple(goal):
            return g
        for d in range(6):
            b = int(model.next_state[a, d])
            nxt = (cell[0] + int(DIRECTIONS[d, 0]), cell[1] + int(DIRECTIONS[d, 1]))
            if b < 0 or grid.state(np.array([nxt]))[0] != CellState.FREE:
                continue
            cost = g + w_n + w_kappa * float(model.step_kappa[a, d])
            if kind == "p":
                cells = (*where, nxt)
                if cells in bad or nxt in where:
                    continue
                child = ("p", cells, b) if len(cells) < H else ("l", nxt, b)
            else:
                child = ("l", nxt, b)
            k += 1
            heapq.heappush(pq, (cost, k, child))
    return math.inf


@pytest.mark.parametrize("rho", [C3_RATIO, 5.0])
def test_constrained_search_is_exact(rho):
    model = auto_model(rho)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(12):
        states = (rng.random((14, 14)) < 0.12).astype(np.uint8)
        states[7, 7] = CellState.FREE  # the start (0, 0)
        g = _open_grid(14, states=states)
        free = g.cells(CellState.FREE)
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        if goal == (0, 0):
            continue
        pose = _pose_in(g, (0, 0), rng)
        d0 = int(g.layout.nearest_direction(pose[2]))
        a0 = model.start_state_with_heading(d0)
        pre = start_prefixes(g, (0, 0), pose, model, a0, rho)
        if pre.shared:
            continue  # left to the re-search; not an exact constraint
        bad = _undrivable(g, _all_prefixes(g, (0, 0), model, a0), rho, pose)
        res = search(g, (0, 0), goal, start_direction=d0, model=model, forbidden=list(pre.forbidden))
        want = _oracle_cost(g, (0, 0), goal, model, a0, bad)
        if res.status is Status.OK:
            assert res.cost_total == pytest.approx(want, abs=1e-9)
            n, _ = blocked_prefix_length(g, res.path.cells[: model.history_cells], rho, pose)
            assert n is None  # the returned path starts along a drivable prefix
            checked += 1
        else:
            assert want == math.inf
    assert checked >= 5


# --- plan() from random exact poses -------------------------------------------------------------


@pytest.mark.parametrize("rho", [C3_RATIO, 5.0, 10.0])
def test_every_ok_plan_from_a_random_pose_is_certified_from_that_pose(rho):
    g = _open_grid(30)
    rng = np.random.default_rng(3)
    ok = 0
    for _ in range(10):
        x, y, yaw = _pose_in(g, (0, 0), rng)
        goal = (int(rng.integers(-12, 13)), int(rng.integers(-12, 13)))
        if max(abs(goal[0]), abs(goal[1])) < 5:
            continue
        res = plan(g, Pose(x, y, yaw), goal, r_min=rho, model="auto")
        if not res.ok:
            # on an open map the only failure is a start the pose cannot drive
            assert res.status is Status.SMOOTHING_FAILED and res.message.startswith(NO_DRIVABLE_START), res.message
            continue
        ok += 1
        cells = res.search.path.cells
        cert = certify(res.smooth, g.layout, cells, rho, start_pose=(x, y, yaw))
        assert cert.ok, cert.reasons
        assert (res.smooth.x[0], res.smooth.y[0], res.smooth.yaw[0]) == pytest.approx((x, y, yaw), abs=1e-9)
        assert np.all(g.state(cells) == CellState.FREE)
    assert ok >= 6


def test_start_corner_variants():
    g = _open_grid()
    cells = np.array([[0, 0], [1, 0], [2, 0]])
    v = start_variants(g, cells)
    corners = [[[0, 0], [0, 1], [1, 0], [2, 0]], [[0, 0], [1, -1], [1, 0], [2, 0]]]
    assert [x.tolist() for x in v] == [cells.tolist(), *corners]
    g = _open_grid(occupied=[(0, 1)])
    assert [x.tolist() for x in start_variants(g, cells)] == [cells.tolist(), [[0, 0], [1, -1], [1, 0], [2, 0]]]


def test_a_start_window_of_full_length_is_honoured_by_the_search():
    # derived rho = 5 (strict start): a full-length window beginning at the start is the path's
    # first window; run from the initial state it is inadmissible and used to be dropped
    model = auto_model(5.0)
    g = _open_grid()
    window = np.array([[0, 0], [0, -1], [-1, -1], [-2, -1]])  # directions 4, 3, 3 after heading 4
    assert model.run([4, 3, 3])[0] < 0 <= model.run([4, 3, 3], model.heading_states[4])[0]
    first = search(g, (0, 0), (-8, -1), start_direction=4, model=model)
    assert first.status is Status.OK and first.path.cells[:4].tolist() == window.tolist()
    again = search(g, (0, 0), (-8, -1), start_direction=4, model=model, forbidden=[window])
    assert again.status is Status.OK and again.path.cells[:4].tolist() != window.tolist()


def test_without_a_yaw_nothing_changes():
    g = _open_grid()
    res = plan(g, Pose(0.3, -0.2, None), (9, 4), r_min=C3_RATIO)
    assert res.ok and "start_prefixes" not in res.timing
    assert c3_model().history_cells == 4


@pytest.mark.parametrize("rho", [C3_RATIO, 5.0])
def test_deeper_filter_rejects_no_drivable_prefix(rho):
    # beyond the history, undrivable prefixes are forbidden as the window of their last H cells
    model = auto_model(rho)
    H, depth = model.history_cells, model.history_cells + 2
    g = _open_grid()
    rng = np.random.default_rng(11)
    for _ in range(5):
        pose = _pose_in(g, (0, 0), rng)
        d0 = int(g.layout.nearest_direction(pose[2]))
        a0 = model.start_state_with_heading(d0)
        pre = start_prefixes(g, (0, 0), pose, model, a0, rho, depth=depth)
        assert all(len(f) <= H for f in pre.forbidden)
        windows = [tuple(map(tuple, f.tolist())) for f in pre.forbidden]
        # brute force over every prefix up to `depth` cells
        prefixes = []

        def walk(cells, a):
            if len(cells) >= 2:
                prefixes.append(tuple(cells))
            if len(cells) == depth:
                return
            for d in range(6):
                b = int(model.next_state[a, d])
                nxt = (cells[-1][0] + int(DIRECTIONS[d, 0]), cells[-1][1] + int(DIRECTIONS[d, 1]))
                if b >= 0 and nxt not in cells:
                    walk([*cells, nxt], b)

        walk([(0, 0)], a0)

        def hit(cells):
            # a forbidden start prefix (fewer than H cells) or a full window anywhere in the cells
            for w in windows:
                if len(w) < H and cells[: len(w)] == w:
                    return True
                if len(w) == H and any(cells[k : k + H] == w for k in range(len(cells) - H + 1)):
                    return True
            return False

        for cells in prefixes:
            n, _ = blocked_prefix_length(g, np.array(cells), rho, pose)
            if n is None:
                assert not hit(cells), cells  # a drivable prefix is never rejected


# --- a yaw between two hex directions -----------------------------------------------------------

# open-map poses whose yaw is near the middle of two hex directions, at r_min / r_c = 10: the
# nearest direction's derived windows begin with no cell the pose can drive (the rule assumes a
# vehicle at most a few degrees off its history), the other adjacent direction's do
BETWEEN_DIRECTIONS = [
    ((-0.7243, -0.1552, 1.443), (18, -17)),
    ((0.2639, -0.5442, 0.5925), (0, -8)),
    ((0.0673, -0.2742, 0.5411), (18, 3)),
    ((-0.1406, 0.5523, -2.5589), (-23, 4)),
    ((-0.5103, -0.001, 1.5355), (-10, 18)),
    ((0.6442, -0.2587, 0.5553), (14, -19)),
    ((-0.5919, -0.3585, -0.4659), (23, -5)),
]


@pytest.mark.parametrize(("pose", "goal"), BETWEEN_DIRECTIONS)
def test_a_yaw_between_two_directions_falls_back_to_the_other_one(pose, goal):
    g = _open_grid(80)
    res = plan(g, Pose(*pose), goal, r_min=10.0, model="auto")
    assert res.ok, res.message
    nearest = int(g.layout.nearest_direction(pose[2]))
    assert res.start.direction in ((nearest + 1) % 6, (nearest - 1) % 6)
    cells = res.search.path.cells
    cert = certify(res.smooth, g.layout, cells, 10.0, start_pose=pose)
    assert cert.ok, cert.reasons
