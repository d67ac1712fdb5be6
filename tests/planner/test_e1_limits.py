"""What E1 (a straight goal off the grid axes) can and cannot give inside a chain of hex cells.

Issue 4 asks, for goals at 0..60 deg in 5 deg steps on an open map, for a path with
max |kappa| <= 2 % of 1/r_min and lateral deviation <= r_c. These tests settle which angles allow
that at all, independently of what the search picks: they try EVERY shortest chain of cells from
the start cell to the goal cell (all orderings of the steps in the two hex directions that bracket
the bearing; every such chain is c3-admissible because its turns alternate +1/-1), and also every
chain with one or two detour cells on either side of the line (any ordering without a 120 deg turn:
a superset of the c3 chains, which only strengthens a negative result), and ask the smoother whether a path with |kappa| <= 2 % of
1/r_min exists inside it (smoothing with r_min / 0.02), with the finest DP pass and a finer one.

Result: at 5, 10, 15 and 30 deg (and their mirrors 55, 50, 45) no chain holds such a path; at 0,
20, 25 (and 35, 40) and 60 deg some chain does. The reason is geometric: the straight ray from a
cell centre passes a cell vertex on the side where it clips a third cell (a 120 deg turn in the
cell sequence), and a path bent around that vertex needs more than 2 % of 1/r_min that close to
the start (at 30 deg the ray runs exactly through the vertex of the start cell).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import numpy as np
import pytest

from hexgrid import Layout
from hexgrid.layout import DIRECTIONS, turn
from planner.primitive_costs import C3_RATIO
from planner.smoothing import DEFAULT_PASSES, DPSettings, smooth

R_MIN = C3_RATIO  # r_c = 1 (apothem)
#: The issue's bound: 2 % of 1/r_min, i.e. a turning radius of 50 r_min.
R_E1 = R_MIN / 0.02
#: The default passes plus one twice as fine as the finest, so a miss is not a coarse binning.
PASSES = DEFAULT_PASSES + (DPSettings(n_samples=21, n_pos=24, n_head=144, n_central=144, split=True),)
LAYOUT = Layout(1.0)


def _goal_steps(deg: float, distance: float) -> tuple[int, int]:
    """Steps in directions 0 and 1 from cell (0, 0) to the cell holding the goal point."""
    a = math.radians(deg)
    q, r = LAYOUT.world_to_cell(np.array([[distance * math.cos(a), distance * math.sin(a)]]))[0]
    assert tuple(DIRECTIONS[0]) == (1, 0) and tuple(DIRECTIONS[1]) == (0, 1)
    return int(q), int(r)


def _sequences(counts: dict[int, int]) -> Iterator[tuple[int, ...]]:
    """Every ordering of the given direction counts without a turn of 120 deg or more."""
    n = sum(counts.values())
    prefix: list[int] = []

    def rec() -> Iterator[tuple[int, ...]]:
        if len(prefix) == n:
            yield tuple(prefix)
            return
        for d, left in counts.items():
            if left and not (prefix and abs(turn(prefix[-1], d)) > 1):
                counts[d] -= 1
                prefix.append(d)
                yield from rec()
                prefix.pop()
                counts[d] += 1

    yield from rec()


def _cells(directions: tuple[int, ...]) -> np.ndarray:
    return np.vstack([[0, 0], np.cumsum(DIRECTIONS[list(directions)], axis=0)])


def _chains_with_a_two_percent_path(deg: float, distance: float, detours: int) -> tuple[int, int]:
    """(chains tried, chains holding a path with |kappa| <= 2 % of 1/r_min) from the cell centre
    heading along the bearing. A detour replaces a step in direction 0 by steps in 5 and 1; their
    order puts the extra cell on the right (5 first) or on the left (1 first)."""
    n0, n1 = _goal_steps(deg, distance)
    tried = found = 0
    for seq in _sequences({0: n0 - detours, 1: n1 + detours, 5: detours}):
        tried += 1
        res = smooth(LAYOUT, _cells(seq), R_E1, start_pose=(0.0, 0.0, math.radians(deg)), passes=PASSES)
        found += res.ok
    return tried, found


def test_the_chain_enumeration_is_complete():
    # all C(n0 + n1, n1) orderings of a shortest path, each a distinct chain ending in the goal cell
    n0, n1 = _goal_steps(15, 20.0)
    seqs = list(_sequences({0: n0, 1: n1, 5: 0}))
    assert len(seqs) == len(set(seqs)) == math.comb(n0 + n1, n1)
    ends = {tuple(_cells(s)[-1]) for s in seqs}
    assert ends == {(n0, n1)}
    # with a detour, no 1 is ever next to a 5 (a 120 deg turn)
    with_detour = list(_sequences({0: n0 - 1, 1: n1 + 1, 5: 1}))
    assert with_detour and all({a, b} != {1, 5} for s in with_detour for a, b in itertools.pairwise(s))
    assert {tuple(_cells(s)[-1]) for s in with_detour} == {(n0, n1)}


@pytest.mark.parametrize(("deg", "distance"), [(5, 20.0), (10, 20.0), (15, 20.0), (30, 14.0)])
def test_no_shortest_chain_holds_a_two_percent_path(deg, distance):
    tried, found = _chains_with_a_two_percent_path(deg, distance, detours=0)
    assert tried >= 10
    assert found == 0


@pytest.mark.slow
@pytest.mark.parametrize("deg", [5, 10, 15])
@pytest.mark.parametrize(("detours", "distance"), [(1, 20.0), (2, 14.0)])
def test_no_chain_with_detours_holds_a_two_percent_path(deg, detours, distance):
    tried, found = _chains_with_a_two_percent_path(deg, distance, detours=detours)
    assert tried >= 100
    assert found == 0


@pytest.mark.parametrize("deg", [20, 25])
def test_some_shortest_chain_holds_a_two_percent_path(deg):
    # the same search finds such chains where the geometry allows, so the negative results above
    # are not a smoother that never succeeds at this radius
    _, found = _chains_with_a_two_percent_path(deg, 20.0, detours=0)
    assert found >= 1


def test_at_30_deg_the_ray_from_the_centre_meets_a_vertex_of_the_start_cell():
    corners = LAYOUT.corners(np.array([[0, 0]]))[0]
    angles = np.degrees(np.arctan2(corners[:, 1], corners[:, 0])) % 360
    assert np.min(np.abs(angles - 30.0)) < 1e-9
