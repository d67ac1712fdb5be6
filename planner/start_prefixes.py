"""Which first cells can a vehicle at an exact start pose drive? (issues #4 and #10)

The search treats a start yaw as a virtual history in the nearest hex direction, from the start
*cell* (design.md section 4); the smoother must start at the exact start *point* with the exact
yaw, up to 30 deg off that direction, and often cannot enter the first cells the search chose.
This module tests the admissible start prefixes with the smoother itself, before the search:

* the prefix tree: every sequence of free cells from the start cell that the motion model admits
  from the start state, up to ``model.history_cells`` cells (the longest prefix that is still one
  lifted state the search can forbid; deeper: see below);
* a prefix is drivable when RibbonDP from the exact pose crosses all its portals
  (planner.smoothing.first_blocked_portal). This is monotone: when it fails at portal j, every
  path beginning with the prefix's first j + 2 cells fails there too, so the tree is pruned at
  the first failing prefix and only the leaves of the drivable part are smoothed;
* the start corner: the smoothed path may clip one free neighbour n of the start cell on its way
  to the first step's cell c1, where n is adjacent to both (the cells c0, n, c1 share a vertex;
  the cell list handed to the smoother is then c0, n, c1, ...). A pose near that vertex, heading
  at it, often cannot enter c1 otherwise; every point of a free cell is safe, and the certificate
  checks the path against the cells it was smoothed in, n included. A prefix is drivable when
  the plain cells or one of the (at most two) corner variants are (:func:`start_variants`);
* the minimal undrivable prefixes become ``forbidden`` windows of planner.search.search, whose
  lifted state (last cell, automaton state after the prefix) no path may then use.

Forbidding a lifted state excludes every path through that state, not only the prefix. Within the
tree this is checked: an undrivable prefix whose lifted state is also reached by a drivable
prefix (possible with a minimised automaton, which merges equivalent histories) is not forbidden
but counted in ``shared``, and left to plan()'s re-search. Outside the tree, a path that reaches
the same lifted state later (re-entering the start cell along the same cells, or, with a
minimised automaton, arriving in an equivalent history) is excluded too.

The tree may go deeper than H = ``model.history_cells`` cells (``depth``): a start pose up to 30
deg off its hex direction can make a turn 5-8 cells out undrivable. A lifted state then no longer
pins the path's start, so an undrivable prefix of more than H cells is forbidden as the full
window of its last H cells, as plan()'s re-search does: conservative, it also excludes any path
that traverses those H cells later without beginning with the prefix (within the tree the same
``shared`` check applies).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hexgrid import DIRECTIONS, HexGrid, direction_between

from .motion_model import MotionModel
from .search import states_after_window
from .smoothing import first_blocked_portal


@dataclass(frozen=True)
class StartPrefixes:
    """Outcome of :func:`start_prefixes`.

    ``forbidden``: cell windows (k, 2), k <= history cells, to pass to ``search(forbidden=...)``:
    the minimal undrivable prefixes (beginning at the start cell), and for an undrivable prefix
    longer than the history the window of its last history cells; ``shared``: the
    undrivable prefixes left out of ``forbidden`` because a drivable prefix reaches the same
    lifted state; ``drivable``: how many tree nodes (prefixes of >= 2 cells) are drivable;
    ``first_steps_drivable``: how many first steps lead to a drivable 2-cell prefix (0: the pose
    can enter no neighbouring cell the model admits); ``smoother_calls`` and ``time_s`` the cost.
    """

    forbidden: tuple[np.ndarray, ...]
    shared: tuple[np.ndarray, ...]
    drivable: int
    first_steps_drivable: int
    smoother_calls: int
    time_s: float


def _corner_cells(grid: HexGrid, cells: np.ndarray) -> list[tuple[np.ndarray, int | None]]:
    """The free cells adjacent to both c0 and c1 of a grid path (N, 2), N >= 2, each with its
    index on the path (None when it is not on it)."""
    d = int(direction_between(cells[:1], cells[1:2])[0])
    index = {tuple(x): i for i, x in enumerate(cells.tolist())}
    out = []
    for side in (1, -1):
        n = cells[0] + DIRECTIONS[(d + side) % 6]
        if grid.is_free(n[None, :])[0]:
            out.append((n, index.get(tuple(n.tolist()))))
    return out


def start_variants(grid: HexGrid, cells: np.ndarray) -> list[np.ndarray]:
    """The cell lists the smoother may use for a grid path (N, 2), N >= 2: the path itself, then
    the path with a start-corner cell inserted after the start cell (each free neighbour of both
    c0 and c1 that is not on the path; see the module doc)."""
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    return [c] + [np.concatenate([c[:1], n[None, :], c[1:]]) for n, on in _corner_cells(grid, c) if on is None]


def blocked_cell(portal: int, corner: bool) -> int:
    """Index on the grid path of the first cell the smoother could not reach when it dead-ended at
    ``portal`` of the plain cells (``corner`` False) or of a start-corner variant, which has one
    cell inserted after the start cell (its portal j is the path's portal j - 1)."""
    return portal + 1 if not corner else max(1, portal)


def blocked_prefix_length(
    grid: HexGrid, cells: np.ndarray, r_min: float, start_pose: tuple[float, float, float], start_corner: bool = True
) -> tuple[int | None, int]:
    """Length (cells) of the shortest prefix of the grid path ``cells`` (N, 2) that neither the
    plain cells nor a start-corner variant (when ``start_corner``) can drive from ``start_pose``,
    None when one drives all of it; and the number of smoother runs.

    Monotone: an extension of the path is blocked at the same length or earlier. (A corner cell
    that the path itself visits at index i gives no variant; a prefix shorter than i + 1 cells,
    which would have it, is never called blocked on that account.)
    """
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    variants = start_variants(grid, c) if start_corner else [c]
    on_path = [on for _, on in _corner_cells(grid, c) if on is not None] if start_corner else []
    worst = max((on + 1 for on in on_path), default=0)
    for runs, variant in enumerate(variants, start=1):
        j = first_blocked_portal(grid.layout, variant, r_min, start_pose=start_pose)
        if j is None:
            return None, runs
        worst = max(worst, blocked_cell(j, corner=runs > 1) + 1)
    return worst, len(variants)


def start_prefixes(
    grid: HexGrid,
    start: tuple[int, int],
    start_pose: tuple[float, float, float],
    model: MotionModel,
    start_state: int,
    r_min: float,
    *,
    start_corner: bool = True,
    depth: int | None = None,
) -> StartPrefixes:
    """Test the admissible start prefixes from ``start`` (cell (q, r)) with the smoother from the
    exact ``start_pose`` (x, y, yaw in m and rad, inside the start cell), ``model`` from its
    ``start_state`` (e.g. ``model.start_state_with_heading(d)``), ``r_min`` (m); ``start_corner``
    False tests the plain cells only (no start-corner variants; for measurements); ``depth``
    the longest prefix tested (cells, default and at least ``model.history_cells`` = H). An
    undrivable prefix of more than H cells is forbidden as the full window of its last H cells
    (conservative, see the module doc).

    Returns the :class:`StartPrefixes`. The start cell must be free (the caller checks it).
    """
    t0 = time.perf_counter()
    layout = grid.layout
    history = model.history_cells
    depth = history if depth is None else max(int(depth), history)
    ns = model.next_state
    pose = (float(start_pose[0]), float(start_pose[1]), float(start_pose[2]))
    calls = 0
    failing: list[tuple[tuple[int, int], ...]] = []
    # lifted state (last cell, automaton state) -> drivable?  for every classified tree node
    node_state: dict[tuple[tuple[int, int], ...], tuple[tuple[int, int], int]] = {}
    drivable_nodes: set[tuple[tuple[int, int], ...]] = set()

    def children(cells: list[tuple[int, int]], a: int) -> list[tuple[tuple[int, int], int]]:
        out = []
        q, r = cells[-1]
        for d in range(6):
            b = int(ns[a, d])
            if b < 0:
                continue
            nxt = (q + int(DIRECTIONS[d, 0]), r + int(DIRECTIONS[d, 1]))
            if nxt in cells:
                continue
            out.append((nxt, b))
        if not out:
            return out
        free = grid.is_free(np.array([c for c, _ in out], dtype=np.int64))
        return [o for o, f in zip(out, free) if f]

    def explore(cells: list[tuple[int, int]], a: int) -> int | None:
        """Classify the subtree of ``cells``; returns the length of an undrivable prefix of
        ``cells`` found on the way (the caller unwinds to it), else None."""
        nonlocal calls
        node_state[tuple(cells)] = (cells[-1], a)
        kids = children(cells, a) if len(cells) < depth else []
        if not kids:
            if len(cells) < 2:
                return None
            bad, runs = blocked_prefix_length(grid, np.array(cells, dtype=np.int64), r_min, pose, start_corner)
            calls += runs
            if bad is None:
                for k in range(2, len(cells) + 1):
                    drivable_nodes.add(tuple(cells[:k]))
                return None
            failing.append(tuple(cells[:bad]))
            for k in range(2, bad):
                drivable_nodes.add(tuple(cells[:k]))
            return bad
        for cell, b in kids:
            cells.append(cell)
            bad = explore(cells, b)
            cells.pop()
            if bad is not None and bad <= len(cells):
                return bad
        return None

    explore([(int(start[0]), int(start[1]))], int(start_state))
    drivable_states = {node_state[n] for n in drivable_nodes}
    forbidden, shared = [], []
    for pre in failing:
        if len(pre) <= history:
            lifted = {node_state[pre]}
            window = np.array(pre, dtype=np.int64)
        else:
            # as planner.search forbids a full window: every state after its last H cells
            window = np.array(pre[-history:], dtype=np.int64)
            states = states_after_window(model, direction_between(window[:-1], window[1:]))
            lifted = {(pre[-1], int(a)) for a in states}
        (shared if lifted & drivable_states else forbidden).append(window)
    first = len({n[:2] for n in drivable_nodes})
    return StartPrefixes(tuple(forbidden), tuple(shared), len(drivable_nodes), first, calls, time.perf_counter() - t0)

