"""planner.search: hand-checked cases, the paper's E1-E3, failure codes, trace, forbidden windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import CellState, Hex, HexGrid, Layout, hex_distance, parse_hexmap
from planner import Status, TraceState, c3_model, cost_table, search, unconstrained_model
from planner.primitives import is_admissible

LAYOUT = Layout(1.0)


def open_grid(radius=20):
    n = 2 * radius + 1
    return HexGrid(LAYOUT, -radius, -radius, np.zeros((n, n), dtype=np.uint8))


def hexmap(rows):
    return parse_hexmap(f"type hex-axial\nr_c 1.0\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n")


def signed_turns(directions):
    t = np.diff(np.asarray(directions)) % 6
    return np.where(t > 3, t - 6, t)


def assert_valid_c3_path(res, grid, start_direction=None):
    cells = res.path.cells
    assert np.all(grid.is_free(cells))
    assert np.all(hex_distance(cells[:-1], cells[1:]) == 1)
    full = ([start_direction] if start_direction is not None else []) + res.path.directions.tolist()
    assert is_admissible(tuple(signed_turns(full)))


def pocket(radius, corridor=6):
    """A hexagonal room of the given radius with a 1-cell corridor leaving it eastwards."""
    states = np.ones((24, 24), dtype=np.uint8)
    grid = HexGrid(LAYOUT, 0, 0, states)
    cells = grid.cells()
    centre = (8, 12)
    free = hex_distance(cells, np.array([centre])) <= radius
    free |= (cells[:, 1] == centre[1]) & (cells[:, 0] >= centre[0]) & (cells[:, 0] <= centre[0] + radius + corridor)
    grid = grid.with_states(np.where(free.reshape(24, 24), CellState.FREE, CellState.OCCUPIED).astype(np.uint8))
    return grid, centre, (centre[0] + radius + corridor, centre[1])


# --- basic behaviour -------------------------------------------------------------------------------


def test_straight_line_hand_checked():
    grid = open_grid(10)
    res = search(grid, (0, 0), (6, 0))
    assert res.status is Status.OK and res.message == "ok"
    assert res.path.cells.tolist() == [[q, 0] for q in range(7)]
    assert res.path.directions.tolist() == [0] * 6
    assert res.path.turns.tolist() == [0] * 5
    assert res.path.primitive_ids.tolist() == [1, 1, 1]
    assert res.cost_cells == 6.0 and res.cost_curvature == 0.0 and res.cost_total == 6.0
    assert res.model == "c3" and res.heuristic == "obstacle_aware"
    assert res.expansions == 7  # the 7 states along the line, nothing else (deepest-first ties)


def test_cost_split_hand_checked_lane_shift():
    # goal (4,-1) from (0,0): best is 4 steps with one lane shift; with curvature_penalty the
    # cheapest shapes are 2 (0,0,-1)... every 4-step path has exactly one window.
    grid = open_grid(8)
    res = search(grid, (0, 0), (4, -1), w_kappa=5.0)
    assert res.status is Status.OK
    assert len(res.path.directions) == 4
    ident = int(res.path.primitive_ids[0])
    assert ident in (2, 3, 4, 8)
    assert res.cost_curvature == pytest.approx(5.0 * cost_table("curvature_penalty")[ident])
    assert res.cost_curvature == pytest.approx(0.5)  # 2 or 8 (0.1) are the cheapest
    assert res.cost_total == pytest.approx(4.5)


def test_hex_and_tuple_endpoints_agree_and_are_deterministic():
    grid = hexmap([
        "..........",
        "...@@@....",
        "....@.....",
        "..@@@@....",
        "..........",
        "....@@@@..",
        "..........",
    ])  # fmt: skip
    a = search(grid, Hex(0, 0), Hex(9, 6), trace=True)
    b = search(grid, (0, 0), np.array([9, 6]), trace=True)
    assert a.status is Status.OK
    for x, y in ((a.path.cells, b.path.cells), (a.trace.cell_states, b.trace.cell_states), (a.trace.arrows, b.trace.arrows)):
        assert np.array_equal(x, y)
    assert a.cost_total == b.cost_total and a.expansions == b.expansions
    assert_valid_c3_path(a, grid)


def test_start_equals_goal_is_a_single_cell_path():
    grid = open_grid(3)
    res = search(grid, (1, 1), (1, 1))
    assert res.status is Status.OK
    assert res.path.cells.tolist() == [[1, 1]]
    assert len(res.path.directions) == 0 and len(res.path.primitive_ids) == 0
    assert res.cost_total == 0.0
    # same heading at both ends: still zero steps
    assert len(search(grid, (1, 1), (1, 1), start_direction=2, goal_direction=2).path.directions) == 0


def test_goal_direction_forces_a_loop_when_start_equals_goal():
    grid = open_grid(8)
    res = search(grid, (0, 0), (0, 0), start_direction=0, goal_direction=3)
    assert res.status is Status.OK
    assert res.path.directions[-1] == 3 and len(res.path.directions) > 6
    assert_valid_c3_path(res, grid, start_direction=0)


def test_headings_constrain_the_first_and_last_steps():
    grid = open_grid(10)
    free_start = search(grid, (0, 0), (-5, 0))
    assert free_start.path.directions.tolist() == [3] * 5
    res = search(grid, (0, 0), (-5, 0), start_direction=0, goal_direction=0)
    assert res.status is Status.OK
    assert res.path.directions[-1] == 0
    assert signed_turns([0, res.path.directions[0]])[0] in (-1, 0, 1)
    assert_valid_c3_path(res, grid, start_direction=0)
    assert res.cost_total > free_start.cost_total
    # the virtual straight history is costed: turning on the very first step costs window 2
    turn_now = search(grid, (0, 0), (0, 1), start_direction=0)
    assert turn_now.path.directions.tolist() == [1]
    assert turn_now.cost_curvature == pytest.approx(5.0 * 0.1)


def test_unconstrained_model_is_the_plain_hex_shortest_path():
    grid, start, goal = pocket(2)
    res = search(grid, start, goal, model="unconstrained", start_direction=3)
    assert res.status is Status.OK and res.model == "unconstrained"
    assert res.cost_total == hex_distance(np.array([start]), np.array([goal]))[0]
    assert res.cost_curvature == 0.0
    same = search(grid, start, goal, model=unconstrained_model())
    assert np.array_equal(same.path.cells, res.path.cells)


def test_motion_model_instance_overrides_cost_table():
    grid = open_grid(10)
    a = search(grid, (0, 0), (3, 5), model=c3_model("ribbon"), cost_table="curvature_penalty")
    b = search(grid, (0, 0), (3, 5), cost_table="ribbon")
    assert a.cost_total == b.cost_total and np.array_equal(a.path.cells, b.path.cells)


def test_user_cost_table_mapping():
    grid = open_grid(10)
    flat = {i: 0.0 for i in range(1, 10)}
    res = search(grid, (0, 0), (3, 5), cost_table=flat)
    assert res.status is Status.OK and res.cost_curvature == 0.0
    assert res.cost_total == search(grid, (0, 0), (3, 5), w_kappa=0.0).cost_total


# --- the paper's experiments E1-E3 ---------------------------------------------------------------


@pytest.mark.parametrize("angle_deg", [0, 10, 20, 30, 40, 50, 60])
def test_e1_open_map_prefers_straight_line_primitives(angle_deg):
    grid = open_grid(40)
    a = math.radians(angle_deg)
    goal = LAYOUT.world_to_cell(np.array([[60 * math.cos(a), 60 * math.sin(a)]]))[0]
    res = search(grid, (0, 0), goal, start_direction=0)
    assert res.status is Status.OK
    ids = res.path.primitive_ids
    assert not np.isin(ids, [5, 7, 9]).any()  # no curvy windows on an open map
    assert np.isin(ids, [1, 3, 6]).mean() >= 0.85


def test_e1_switching_from_straight_to_zigzag_goes_through_2_and_3():
    grid = open_grid(40)
    a = math.radians(10)
    goal = LAYOUT.world_to_cell(np.array([[60 * math.cos(a), 60 * math.sin(a)]]))[0]
    ids = search(grid, (0, 0), goal, start_direction=0).path.primitive_ids.tolist()
    first6 = ids.index(6)
    assert set(ids[: first6 - 2]) == {1}
    assert ids[first6 - 2 : first6] == [2, 3]
    assert set(ids[first6:]) == {6}


def test_e2_narrow_pocket_needs_a_turning_manoeuvre():
    grid, start, goal = pocket(4)
    res = search(grid, start, goal, start_direction=3, trace=True)  # facing into the pocket
    assert res.status is Status.OK
    assert_valid_c3_path(res, grid, start_direction=3)
    assert res.path.directions[-1] == 0
    net_turn = int(np.sum(signed_turns([3, *res.path.directions.tolist()])))
    assert abs(net_turn) == 3  # a 180 deg turn made of single 60 deg turns
    straight = search(grid, start, goal, start_direction=3, model="unconstrained")
    assert len(res.path.directions) >= 2 * len(straight.path.directions)


def test_e2_too_narrow_pocket_has_no_admissible_path():
    grid, start, goal = pocket(3)
    res = search(grid, start, goal, start_direction=3, trace=True)
    assert res.status is Status.NO_VALID_PATH and res.path is None
    assert res.expansions > 0 and res.trace is not None
    assert search(grid, start, goal, start_direction=3, model="unconstrained").status is Status.OK
    assert search(grid, start, goal, start_direction=0).status is Status.OK  # facing the exit


def test_e3_cost_tables_trade_length_for_smoothness():
    grid = open_grid(20)
    runs = {
        t: search(grid, (0, 0), (-10, 5), start_direction=0, goal_direction=3, cost_table=t)
        for t in ("ribbon", "adapted_ribbon", "curvature_penalty")
    }
    length = {t: len(r.path.directions) for t, r in runs.items()}
    sharp = {t: int(np.isin(r.path.primitive_ids, [5, 7, 9]).sum()) for t, r in runs.items()}
    # ribbon: short with sharp turns; adapted: longer; curvature penalty: longest and smoothest
    assert length["ribbon"] < length["adapted_ribbon"] < length["curvature_penalty"]
    assert sharp["ribbon"] >= sharp["adapted_ribbon"] > sharp["curvature_penalty"]
    # and each path is optimal for its own table
    for t, r in runs.items():
        table = cost_table(t)
        model = c3_model(t)
        for other in runs.values():
            _, kappa = model.run(other.path.directions, model.start_state_with_heading(0))
            assert r.cost_total <= len(other.path.directions) + 5.0 * kappa + 1e-12
        assert r.cost_curvature >= 5.0 * table[r.path.primitive_ids].sum() - 1e-12


# --- trace -----------------------------------------------------------------------------------------


def test_trace_states_and_arrows():
    grid = hexmap([
        "........",
        "..@@@...",
        "...?....",
        "........",
    ])  # fmt: skip
    res = search(grid, (0, 0), (7, 3), trace=True)
    tr = res.trace
    assert tr.cell_states.shape == grid.shape
    assert tr.cell_states[0, 0] == TraceState.START and tr.cell_states[3, 7] == TraceState.TARGET
    assert tr.cell_states[1, 2] == TraceState.OCCUPIED and tr.cell_states[2, 3] == TraceState.OCCUPIED
    assert {TraceState.CLOSED, TraceState.OPEN} <= set(np.unique(tr.cell_states).tolist())
    assert tr.arrows.shape == (res.expansions - 1, 2, 2)  # every expanded state but the start
    assert np.all(hex_distance(tr.arrows[:, 0], tr.arrows[:, 1]) == 1)
    assert search(grid, (0, 0), (7, 3)).trace is None


def test_trace_marks_dead_ends():
    # heading east into a one-cell dead end: the state there has no admissible successor
    grid = hexmap(["..@..."])
    res = search(grid, (0, 0), (5, 0), start_direction=0, heuristic="euclidean", trace=True)
    assert res.status is Status.NO_VALID_PATH
    assert res.trace.cell_states[0].tolist()[:3] == [TraceState.START, TraceState.DEAD, TraceState.OCCUPIED]
    assert res.trace.cell_states[0, 5] == TraceState.TARGET


# --- forbidden windows -----------------------------------------------------------------------------


def test_forbidden_window_is_avoided():
    grid = open_grid(12)
    base = search(grid, (0, 0), (6, 4), start_direction=0)
    cells = base.path.cells
    window = cells[3:7]
    res = search(grid, (0, 0), (6, 4), start_direction=0, forbidden=[window])
    assert res.status is Status.OK
    assert res.cost_total >= base.cost_total
    for i in range(len(res.path.cells) - 3):
        assert not np.array_equal(res.path.cells[i : i + 4], window)
    assert_valid_c3_path(res, grid, start_direction=0)


def test_short_forbidden_window_at_the_start():
    grid = open_grid(12)
    base = search(grid, (0, 0), (6, 0))
    res = search(grid, (0, 0), (6, 0), forbidden=[[(0, 0), (1, 0)]])
    assert base.path.cells[1].tolist() == [1, 0]
    assert res.status is Status.OK and res.path.cells[1].tolist() != [1, 0]
    assert res.cost_total > base.cost_total
    assert search(grid, (0, 0), (6, 0), forbidden=[[(0, 0)]]).status is Status.NO_VALID_PATH


@pytest.mark.parametrize(
    "window, fragment",
    [
        ([(1, 0), (2, 0)], "must begin at the start"),
        ([(0, 0), (2, 0)], "consecutive neighbours"),
        ([(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)], "has 5 cells"),
        ([], "has 0 cells"),
        ([(0.5, 0)], "integer (q, r) pair"),
        (5, "sequence of cells"),
    ],
)
def test_bad_forbidden_windows(window, fragment):
    res = search(open_grid(5), (0, 0), (3, 0), forbidden=[window])
    assert res.status is Status.INVALID_INPUT and fragment in res.message


@pytest.mark.parametrize("forbidden", [None, 3, "ab"])
def test_forbidden_must_be_a_sequence(forbidden):
    res = search(open_grid(5), (0, 0), (3, 0), forbidden=forbidden)
    assert res.status is Status.INVALID_INPUT and "sequence of cell windows" in res.message


def test_forbidden_windows_that_no_path_can_use_are_ignored():
    grid = open_grid(5)
    base = search(grid, (0, 0), (3, 0))
    # an inadmissible window (two equal 60 deg turns in a row) and one ending outside the grid
    # change nothing
    res = search(grid, (0, 0), (3, 0), forbidden=[[(0, 0), (1, 0), (1, 1), (0, 1)], [(4, 0), (5, 0), (6, 0), (7, 0)]])
    assert res.status is Status.OK and res.cost_total == base.cost_total


# --- failure codes ---------------------------------------------------------------------------------


def failure_grid():
    states = np.zeros((5, 6), dtype=np.uint8)
    states[0, 5] = CellState.OUTSIDE
    states[2, 2] = CellState.OCCUPIED
    states[3, 3] = CellState.UNKNOWN
    return HexGrid(LAYOUT, 0, 0, states)


@pytest.mark.parametrize(
    "start, goal, status",
    [
        ((-1, 0), (0, 0), Status.START_OUTSIDE_MAP),
        ((5, 0), (0, 0), Status.START_OUTSIDE_MAP),  # stored, but OUTSIDE
        ((0, 0), (0, 9), Status.GOAL_OUTSIDE_MAP),
        ((2, 2), (0, 0), Status.START_OCCUPIED),
        ((3, 3), (0, 0), Status.START_OCCUPIED),  # unknown is not free
        ((0, 0), (2, 2), Status.GOAL_OCCUPIED),
        ((0, 0), (3, 3), Status.GOAL_OCCUPIED),
    ],
)
def test_endpoint_failures(start, goal, status):
    res = search(failure_grid(), start, goal)
    assert res.status is status and res.path is None
    assert str(start if "START" in status.value else goal) in res.message
    assert math.isinf(res.cost_total) and res.expansions == 0


def test_no_valid_path_walled_off_goal():
    grid = hexmap([
        "......",
        "...@@@",
        "...@..",
        "...@@.",
    ])  # fmt: skip
    grid = grid.with_states(np.where(grid.states == 0, 0, 1).astype(np.uint8))
    for h in ("euclidean", "obstacle_aware"):
        res = search(grid, (0, 0), (4, 2), heuristic=h)
        assert res.status is Status.NO_VALID_PATH and res.path is None
        assert ("no admissible path" if h == "euclidean" else "cannot be reached") in res.message


def test_timeout():
    grid = open_grid(150)
    states = grid.states.copy()
    states[150 + 1, 150 - 1 : 150 + 2] = CellState.OCCUPIED  # ring the goal (0, 0) in
    states[150 - 1, 150 - 1 : 150 + 2] = CellState.OCCUPIED
    states[150, 150 - 1] = states[150, 150 + 1] = CellState.OCCUPIED
    grid = grid.with_states(states)
    res = search(grid, (-140, 0), (0, 0), heuristic="euclidean", timeout_s=1e-6)
    assert res.status is Status.TIMEOUT and res.path is None
    assert res.expansions > 0 and "timeout" in res.message


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(w_n=0.0), "w_n must be finite and > 0"),
        (dict(w_n=math.nan), "w_n must be finite"),
        (dict(w_n="1"), "w_n must be a number"),
        (dict(w_kappa=-1.0), "w_kappa must be finite and >= 0"),
        (dict(w_kappa=math.inf), "w_kappa must be finite"),
        (dict(timeout_s=0.0), "timeout_s must be finite and > 0"),
        (dict(heuristic="manhattan"), "unknown heuristic 'manhattan'"),
        (dict(model="c4"), "unknown model 'c4'"),
        (dict(cost_table="smooth"), "unknown cost table 'smooth'"),
        (dict(cost_table={1: 0.0}), "missing primitive ID(s) 2"),
        (dict(start_direction=6), "start_direction must be a direction index"),
        (dict(goal_direction=True), "goal_direction must be a direction index"),
        (dict(goal_direction=1.0), "goal_direction must be a direction index"),
        (dict(model="unconstrained", goal_direction=1), "does not track directions"),
    ],
)
def test_invalid_parameters(kwargs, fragment):
    res = search(open_grid(4), (0, 0), (2, 2), **kwargs)
    assert res.status is Status.INVALID_INPUT and fragment in res.message, res.message


@pytest.mark.parametrize("start", [(0,), "ab", (0, 1, 2), (0.5, 1.0), None])
def test_invalid_cells(start):
    res = search(open_grid(4), start, (2, 2))
    assert res.status is Status.INVALID_INPUT and "start must be" in res.message


def test_invalid_grid():
    res = search("not a grid", (0, 0), (1, 1))
    assert res.status is Status.INVALID_INPUT and "HexGrid" in res.message


# --- properties ------------------------------------------------------------------------------------


def grid_of_cells(free_cells, blocked_cells):
    """The smallest HexGrid storing all given cells; unlisted stored cells are OUTSIDE."""
    allc = np.concatenate([free_cells, blocked_cells]).reshape(-1, 2)
    q0, r0 = allc.min(axis=0)
    w, h = allc.max(axis=0) - (q0, r0) + 1
    states = np.full((h, w), CellState.OUTSIDE, dtype=np.uint8)
    states[free_cells[:, 1] - r0, free_cells[:, 0] - q0] = CellState.FREE
    if len(blocked_cells):
        states[blocked_cells[:, 1] - r0, blocked_cells[:, 0] - q0] = CellState.OCCUPIED
    return HexGrid(LAYOUT, int(q0), int(r0), states)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    k=st.integers(1, 5),
    mirror=st.booleans(),
    headings=st.booleans(),
    table=st.sampled_from(["ribbon", "adapted_ribbon", "curvature_penalty"]),
)
def test_cost_is_invariant_under_rotation_and_mirroring(seed, k, mirror, headings, table):
    from hexgrid import rotate_cells

    rng = np.random.default_rng(seed)
    cells = np.stack(np.meshgrid(np.arange(-5, 6), np.arange(-5, 6)), axis=-1).reshape(-1, 2)
    cells = cells[hex_distance(cells, np.zeros((1, 2), dtype=np.int64)) <= 5]
    blocked = rng.random(len(cells)) < 0.25
    free = cells[~blocked]
    start, goal = free[rng.choice(len(free), 2, replace=False)]
    sd, gd = (int(rng.integers(6)), int(rng.integers(6))) if headings else (None, None)

    def transform(c):
        c = np.asarray(c).reshape(-1, 2)
        if mirror:  # reflection across the q axis: (q, r) -> (q + r, -r)
            c = np.stack([c[:, 0] + c[:, 1], -c[:, 1]], axis=1)
        return rotate_cells(c, k)

    def transform_dir(d):
        if d is None:
            return None
        d = (-d) % 6 if mirror else d
        return (d + k) % 6

    a = search(grid_of_cells(free, cells[blocked]), tuple(start), tuple(goal), start_direction=sd,
               goal_direction=gd, cost_table=table)  # fmt: skip
    b = search(grid_of_cells(transform(free), transform(cells[blocked])), tuple(transform(start)[0]),
               tuple(transform(goal)[0]), start_direction=transform_dir(sd), goal_direction=transform_dir(gd),
               cost_table=table)  # fmt: skip
    assert a.status is b.status
    if a.status is Status.OK:
        assert a.cost_total == pytest.approx(b.cost_total, abs=1e-9)
