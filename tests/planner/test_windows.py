"""Derived window rules (planner.windows, planner.derived_model): the paper's 17 windows, monotonicity,
certified witnesses, automaton minimisation, search over derived tables and model = "auto"."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexgrid import CellState, HexGrid, Layout
from planner import Status, certify, plan, search
from planner.derived_model import (
    AUTO_RATIO_LIMIT,
    auto_model,
    can_turn,
    derive_rule,
    shipped_table,
    table_model,
)
from planner.derived_tables import SHIPPED_TABLES
from planner.motion_model import c3_model, minimise
from planner.primitives import ADMISSIBLE_TRIPLES, canonical
from planner.windows import (
    DERIVATION_VERSION,
    GRID_HEADING_POSE,
    OFFSET_HEADING_BAND,
    OFFSET_RATIO_MARGIN,
    PERIOD3_RATIO,
    START_HEADING_OFFSETS,
    WindowDerivationError,
    WindowTable,
    derive_windows,
    exit_cells,
    feasibility_ratio,
    mirror,
    start_poses,
    witness,
)

C3 = 3.329


@pytest.fixture(scope="module")
def paper() -> WindowTable:
    return derive_windows(C3, 5)


def _all(table: WindowTable) -> set:
    return set(table.windows) | {mirror(w) for w in table.windows}


def test_paper_ratio_gives_exactly_the_17_c3_windows(paper):
    assert paper.n_windows == 17
    assert _all(paper) == set(ADMISSIBLE_TRIPLES)
    assert len(paper.windows) == 9  # the paper's 9 classes
    # the paper's conditions (grid heading) already suffice for every one of them
    assert paper.strict == frozenset(paper.windows)
    assert paper.closed is True
    # the hardest primitive, ID 9 (1,0,1), saturates the curvature; straight costs nothing
    assert paper.windows[(1, 0, 1)] == pytest.approx(1.0, abs=0.02)
    assert paper.windows[(0, 0, 0)] == 0.0


def test_paper_ratio_model_has_the_language_of_c3(paper):
    derived, ref = table_model(paper), c3_model()
    rng = np.random.default_rng(3)
    for _ in range(300):
        dirs = np.cumsum(rng.choice([-1, 0, 0, 1], size=rng.integers(1, 14))) % 6
        assert (derived.run(dirs)[0] < 0) == (ref.run(dirs)[0] < 0), dirs


def test_forbidden_pair_windows_are_infeasible_at_the_paper_ratio():
    # ribbon-and-primitives.md 3.4: the pair (1,1) <= 2.375 R (exit), 120 deg turns <= 1.4 R, below
    # 3.329 A = 2.883 R even with the start heading band, so no window containing them is a candidate
    for w in [(1, 1), (2,), (0, 2)]:
        assert not witness(w, C3)[0].ok, w
    # ID 9 is feasible with the grid heading (exit limit 37/11 R = 3.88 A)
    res, pose, _ = witness((1, 0, 1), C3)
    assert res.ok and pose == GRID_HEADING_POSE


@pytest.mark.parametrize("n", [5, 6])
def test_monotone_in_rho(n):
    tables = [derive_windows(rho, n) for rho in (C3, 5.0, 7.0)]
    for finer, coarser in zip(tables[1:], tables[:-1]):
        assert _all(finer) <= _all(coarser)
        assert finer.strict <= coarser.strict | set(coarser.windows)


def test_monotone_in_rho_for_the_shipped_long_windows():
    t7, t8 = shipped_table(7.0), shipped_table(8.0)
    assert t7.n == t8.n == 8
    assert _all(t8) <= _all(t7)


def test_sub_windows_of_admissible_windows_are_admissible():
    tab = derive_windows(5.0, 6)
    shorter = _all(derive_windows(5.0, 5))
    for w in _all(tab):
        assert w[1:] in shorter and w[:-1] in shorter


@pytest.mark.parametrize(
    "rho, n, goal, start",
    [(C3, 5, "exit", "centre"), (5.0, 5, "exit", "centre"), (8.0, 6, "exit", "centre"),
     (10.0, 6, "exit_or_undo", "centre"), (13.0, 6, "exit_or_undo", "offset")],
)  # fmt: skip
def test_every_witness_is_certified(rho, n, goal, start):
    tab = derive_windows(rho, n, goal, start)
    assert tab.windows and tab.goal == goal and tab.start == start
    layout = Layout(1.0)
    offset_used = False
    judged_at = feasibility_ratio(rho, start)
    assert judged_at == (rho * (1 + OFFSET_RATIO_MARGIN) if start == "offset" else rho)
    for w in tab.windows:
        res, pose, cells = witness(w, judged_at, goal, start)
        assert res.ok
        assert pose in start_poses(start, w[0])
        assert (pose == GRID_HEADING_POSE) == (w in tab.strict)
        if pose[:2] != (0.0, 0.0):
            # an off-centre start only for a window that turns at once, turned towards that turn
            offset_used = True
            assert start == "offset" and w[0] == 1
            assert pose[1] < 0 and 0.0 <= pose[2] <= OFFSET_HEADING_BAND + 1e-12
        else:
            assert abs(pose[2]) <= math.radians(30) + 1e-12
        straight = exit_cells(w)
        if goal == "exit":
            assert np.array_equal(cells, straight)
        else:
            assert np.array_equal(cells, straight) or np.array_equal(cells, exit_cells(w, undo=True))
        assert np.array_equal(cells[:-1], straight[:-1])
        cert = certify(res.path, layout, cells, judged_at, start_pose=pose)
        assert cert.ok, (w, cert.reasons)
        # the witness really leaves the window: it ends in the continuation cell
        end = np.array([[res.path.x[-1], res.path.y[-1]]])
        assert tuple(layout.world_to_cell(end)[0]) == tuple(cells[-1])
    assert offset_used == (start == "offset")


def test_offset_starts_let_a_fine_rule_finish_a_turn():
    # at rho = 13 the end of a gentle 60 deg turn, (1, 0, 0): the last step in the old direction,
    # then straight on in the new one, is infeasible from the first cell's centre (the vehicle
    # would have to turn 60 deg within 2.5 cells) but feasible from the right of the centre with
    # the heading already turned left, which is how a vehicle finishing the turn crosses that cell
    assert not witness((1, 0, 0), 13.0, "exit_or_undo", "centre")[0].ok
    res, pose, _ = witness((1, 0, 0), 13.0, "exit_or_undo", "offset")
    assert res.ok and pose[1] < 0 < pose[2]
    # a window that starts straight gets no offset poses: c0, c1, c2 in a row bound the heading
    assert start_poses("offset", 0) == start_poses("centre", 0) == start_poses("centre", 1)
    assert len(start_poses("offset", -1)) > len(start_poses("centre"))
    assert all(y > 0 and yaw <= 0 for _, y, yaw in start_poses("offset", -1)[len(START_HEADING_OFFSETS) :])
    with pytest.raises(ValueError):
        start_poses("everywhere")


def test_exit_cells_undo_the_last_turn():
    assert np.array_equal(exit_cells((0, 1))[-1] - exit_cells((0, 1))[-2], exit_cells((0, 1))[-2] - exit_cells((0, 1))[-3])
    undo = exit_cells((0, 1), undo=True)
    assert np.array_equal(undo[-1] - undo[-2], undo[1] - undo[0])  # back to the first direction
    assert np.array_equal(exit_cells((1, 0), undo=True), exit_cells((1, 0)))
    with pytest.raises(ValueError):
        witness((0, 0), 5.0, "centre")
    with pytest.raises(ValueError):
        witness((0, 0), 5.0, "exit", "anywhere")


def _matches_shipped(fresh: WindowTable, data: dict) -> None:
    assert (fresh.goal, fresh.start, fresh.closed) == (data["goal"], data["start"], data["closed"])
    assert set(fresh.windows) == set(data["windows"])
    assert fresh.strict == frozenset(data["strict"])
    for w, c in data["windows"].items():
        assert fresh.windows[w] == pytest.approx(c, abs=1e-6)


def test_shipped_tables_match_a_fresh_derivation():
    for (rho, n, version), data in SHIPPED_TABLES.items():
        assert version == DERIVATION_VERSION
        if n > 5:
            continue  # the long ones take seconds each: two of them below
        _matches_shipped(derive_windows(rho, n, data["goal"], data["start"]), data)


@pytest.mark.parametrize("rho", [11.0, 12.0])
def test_derive_rule_reproduces_the_shipped_fine_tables(rho):
    # the whole automatic choice (modes tried in order, n) lands on the shipped rule: centre starts
    # still work at 11, offset starts (judged 7.5 % finer) are needed from 12 on
    ((key, data),) = [(k, v) for k, v in SHIPPED_TABLES.items() if k[0] == rho]
    fresh = derive_rule(rho)
    assert fresh.key == key
    _matches_shipped(fresh, data)


# (rho: windows with mirrors, automaton states before / after minimisation) of the shipped tables,
# as docs/benchmarks.md quotes them
SHIPPED_COUNTS = {
    5.0: (15, 97, 67), 6.0: (327, 2341, 1465), 7.0: (127, 991, 655), 8.0: (59, 583, 319),
    9.0: (79, 643, 379), 10.0: (123, 1129, 637), 11.0: (123, 1129, 613), 12.0: (71, 619, 367),
    13.0: (71, 619, 367),
}  # fmt: skip


def test_shipped_table_state_counts():
    assert sorted(SHIPPED_COUNTS) == sorted(k[0] for k in SHIPPED_TABLES)
    for rho, (windows, full, small) in SHIPPED_COUNTS.items():
        tab = shipped_table(rho)
        assert tab.n_windows == windows
        assert table_model(tab, minimal=False).n_states == full
        m = table_model(tab)
        assert m.n_states == small and can_turn(m)


def _random_directions(rng, count):
    return np.cumsum(rng.choice([-2, -1, 0, 0, 1, 2], size=count)) % 6


@pytest.mark.parametrize("rho", [5.0, 8.0])
def test_minimisation_preserves_the_language_and_costs(rho):
    tab = shipped_table(rho)
    full, small = table_model(tab, minimal=False), table_model(tab)
    assert small.n_states < full.n_states
    assert minimise(small).n_states == small.n_states  # already minimal
    rng = np.random.default_rng(int(rho))
    for _ in range(400):
        dirs = _random_directions(rng, int(rng.integers(1, 3 * tab.n)))
        for sf, ss in [(None, None)] + [(int(full.heading_states[d]), int(small.heading_states[d])) for d in (0, 3)]:
            af, cf = full.run(dirs, sf)
            as_, cs = small.run(dirs, ss)
            assert (af < 0) == (as_ < 0)
            assert cf == pytest.approx(cs)
            if af >= 0:
                assert full.last_direction[af] == small.last_direction[as_]


def _strict_path(tab: WindowTable, turns: tuple) -> bool:
    """A path from the initial state: every window admissible, the first one strict."""
    return tab.admits_path(turns) and tab.admits_from_grid_heading(turns[: tab.n - 2])


def test_model_language_is_the_window_rule():
    tab = shipped_table(8.0)
    m = table_model(tab)
    rng = np.random.default_rng(0)
    accepted = from_heading = 0
    for _ in range(2000):
        # mostly straight with rare turns, so that some sequences are admissible
        dirs = np.cumsum(rng.choice([0] * 6 + [-1, 1], size=int(rng.integers(2, 20)))) % 6
        turns = tuple(int(t) for t in (np.diff(dirs) + 3) % 6 - 3)
        ok = m.run(dirs)[0] >= 0
        assert ok == _strict_path(tab, turns)
        accepted += ok
        # a start heading d behaves like a first step in d
        head = m.run(dirs[1:], int(m.heading_states[dirs[0]]))[0] >= 0
        assert head == ok
        from_heading += head
    assert 0 < accepted < 2000


def test_search_over_a_derived_table_uses_admissible_windows_only():
    rng = np.random.default_rng(5)
    for rho in (5.0, 8.0):
        tab = shipped_table(rho)
        model = table_model(tab)
        found = 0
        for _ in range(12):
            states = (rng.random((30, 30)) < 0.12).astype(np.uint8)
            g = HexGrid(Layout(1.0), 0, 0, states)
            free = g.cells(CellState.FREE)
            a, b = free[rng.choice(len(free), 2, replace=False)]
            res = search(g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), model=model)
            if res.path is None:
                continue
            found += 1
            turns = tuple(int(t) for t in res.path.turns)
            assert tab.admits_path(turns)
            # no start heading: the first window is feasible from the grid heading
            first = turns[: tab.n - 2]
            assert tab.admits_from_grid_heading(first)
        assert found >= 6


def test_auto_model_selection():
    assert auto_model(C3).name == "c3"
    assert auto_model(1.0).name == "c3"
    m5 = auto_model(5.0)
    assert m5.name == "derived(rho=5,n=5)" and can_turn(m5)
    assert auto_model(8.0).history_cells == 7  # n = 8 cells: 6 turns, states remember 5 + heading
    m10 = auto_model(10.0)
    assert m10.name == "derived(rho=10,n=9)" and can_turn(m10)
    assert shipped_table(10.0).goal == "exit_or_undo" and shipped_table(8.0).goal == "exit"
    assert shipped_table(11.0).start == "centre" and shipped_table(13.0).start == "offset"
    m13 = auto_model(13.0)
    assert m13.name == "derived(rho=13,n=8)" and can_turn(m13)
    # rho 15 derives (offset starts) but is not shipped: its rule admits no 30 deg zig-zag, the
    # straight line between two hex axes, so half the start poses on an open map cannot start
    assert AUTO_RATIO_LIMIT == 13.0 == max(k[0] for k in SHIPPED_TABLES)
    with pytest.raises(WindowDerivationError) as info:
        auto_model(25.0)
    assert info.value.rho == 25.0 and "too large" in str(info.value)
    for bad in (0.0, -1.0, math.nan, math.inf, "5", True):
        with pytest.raises(ValueError):
            auto_model(bad)


def test_auto_model_asks_the_table_source_for_unshipped_ratios():
    asked = []

    def source(rho):
        asked.append(rho)
        return derive_windows(rho, 5)

    assert auto_model(5.5, table_source=source).name == "derived(rho=5.5,n=5)"
    assert asked == [5.5]
    auto_model(5.0, table_source=source)  # shipped: not asked
    assert asked == [5.5]


def test_plan_with_auto_model_on_fine_cells():
    g = HexGrid(Layout(0.5), 0, 0, np.zeros((40, 40), np.uint8))
    res = plan(g, (3, 20), (35, 5), r_min=2.5, model="auto")  # rho = 5
    assert res.status is Status.OK and res.certificate.ok
    assert res.search.model == "derived(rho=5,n=5)"
    assert plan(g, (3, 20), (35, 5), r_min=1.5, model="auto").search.model == "c3"
    bad = plan(g, (3, 20), (35, 5), r_min=12.5, model="auto")  # rho = 25
    assert bad.status is Status.INVALID_INPUT and "too large" in bad.message


def test_derive_rule_choice_of_n():
    assert derive_rule(C3).n == 5
    assert derive_rule(5.0).n == 5
    # above 18/pi the turn-every-third-step circle is too tight: windows must see two periods
    assert PERIOD3_RATIO == pytest.approx(5.7296, abs=1e-4)
    assert shipped_table(6.0).n >= 8 and shipped_table(7.0).n >= 8
    with pytest.raises(WindowDerivationError):
        derive_rule(25.0, 6)  # too fine: no window with a turn survives
    with pytest.raises(ValueError):
        derive_rule(5.0, 2)


def test_window_table_validation():
    with pytest.raises(ValueError):
        WindowTable(5.0, 5, {(0, 0): 0.0})
    with pytest.raises(ValueError):
        WindowTable(5.0, 5, {(-1, 0, 0): 0.0})  # not canonical
    with pytest.raises(ValueError):
        WindowTable(5.0, 5, {(0, 0, 0): 0.0}, frozenset({(0, 0, 1)}))
    t = WindowTable(5.0, 5, {(0, 0, 0): 0.0, (1, 0, 0): 0.5})
    assert t.cost((-1, 0, 0)) == 0.5 and t.admits((-1,)) and not t.admits((0, 1))
    with pytest.raises(KeyError):
        t.cost((0, 0, 1))
    assert canonical((-1, 0, 0)) in t.windows
