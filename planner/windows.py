"""Admissible windows of n cells for any ratio rho = r_min / r_c, derived geometrically (issue 10).

The paper's 5-cell rule (case c3) holds for rho <= 3.329 (r_c = apothem). Finer cells (larger
rho) need longer windows. A *window* is a grid path of n cells, written as its n - 2 turns (units
of 60 deg, +1 = left). It is **feasible** at rho when a G1 path with |kappa| <= 1/r_min exists
inside its cells from the first cell's centre, heading along the first step or up to
``START_HEADING_BAND`` (30 deg) off it, that crosses the far edge of the last cell (the edge a
straight continuation would cross; the ``exit`` goal of ribbon-and-primitives.md 3.2). The heading
band is what a sliding window needs: inside a long path the vehicle crosses a window's first
cell at up to 30 deg off the step direction (a straight line 30 deg off the axis is the zig-zag
(1,-1,1,...)); with the grid heading alone, no window that starts with a turn is feasible for
rho >= 5 and finer rules could never turn. At rho = 3.329 the band changes nothing (still the
paper's 17 windows). We decide feasibility with the ribbon smoother (RibbonDP) on the
window plus one straight continuation cell, whose portal is exactly that far edge; the smoother's
path is the window's *witness*, and planner.certify can check it independently.

Derivation is by sub-window pruning: a window of length L is only a candidate when both of its
(L-1)-cell sub-windows (drop the first or the last turn) are admissible, so a window that ends in
a pattern the next window could not continue (ribbon-and-primitives.md 3.4: (0,1,1)) is never
admitted, and the number of smoother calls stays small. Mirror images (all turns negated) are
feasible together, so only the canonical representative (first non-zero turn positive) is
planned. Turns of +-2 (120 deg) are candidates of the ``exit`` derivation; their windows are
infeasible for every rho >= 1.4 R (ribbon-and-primitives.md 3.4), so they never survive here.

The cost of a window is the length-weighted median of |kappa| x r_min of its witness inside its
own cells (the paper's primitive cost measure, as in planner.primitive_costs).

For rho >= 12 even ``exit_or_undo`` from the centre admits no rule that turns: a window that
turns at once (first turn t1 != 0, cells c0 -> c1 -> c2 round a corner) is crossed by a vehicle
heading anywhere between the two step directions, up to 60 deg off the first step (a line at
45 deg steps d0, d1, d1, d0, ...), and such a vehicle crosses c0 off its centre, on the side away
from the turn. The ``offset`` start (:data:`STARTS`) admits that: after the centre poses, a window
with t1 != 0 also tries start points on c0's chord perpendicular to the first step,
:data:`START_LATERAL_OFFSETS` apothems away from the turn's side, heading 0 ..
:data:`OFFSET_HEADING_BAND` (50 deg) towards the turn. A window with t1 = 0 keeps the centre
poses: c0, c1, c2 in a row bound the heading to about 30 deg, which the centre band covers.
(Offset starts for every window, headings to both sides, admit too much: 64 % of searched paths
certified at rho = 13 against 97 % with this rule.) Offset windows are judged with an r_min
:data:`OFFSET_RATIO_MARGIN` (7.5 %) larger than the table's, which brings first-try certification
from 80-97 % to 99.6-100 % (:func:`feasibility_ratio`).

``n`` is chosen automatically by planner.derived_model.derive_rule (smallest n >= 5, or >= 8 when
rho > 18/pi, see :data:`PERIOD3_RATIO`, whose rule lets a vehicle turn 60 deg and drive straight
again and that is *closed*: every (n+1)-cell candidate is feasible, so the next longer window
forbids nothing more), or given.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from hexgrid import DIRECTIONS, Layout

from .errors import PlannerError
from .primitive_costs import primitive_cells
from .primitives import canonical
from .smoothing import DPSettings, SmoothResult, smooth, weighted_median_abs_kappa

#: Bump whenever the feasibility test or the cost changes: cached tables carry it (2: ``offset`` starts).
DERIVATION_VERSION = 2
#: Smallest window length considered by the automatic choice (the paper's n).
MIN_WINDOW_CELLS = 5
#: A 60 deg turn every third step, sustained, is a circle of radius 3 * 2 r_c / (pi / 3) =
#: 18/pi r_c = 5.73 r_c. Every 5-cell window of it is feasible for larger r_min, so above this
#: ratio a rule must see two of its periods (6 turns: n = 8) to exclude it (measured at rho = 6:
#: 1.4 % of searched paths failed with n = 5, none with n = 8).
PERIOD3_RATIO = 18.0 / math.pi
PERIOD3_WINDOW_CELLS = 8
#: Largest window length the automatic choice tries.
MAX_WINDOW_CELLS = 9
#: Turns tried as single-turn windows (canonical: no negative first turn; 120 deg turns die at once).
FIRST_TURNS: tuple[int, ...] = (0, 1, 2)
#: Turns appended to longer windows: 120 deg turns are infeasible for every rho >= 1.4 R
#: (ribbon-and-primitives.md 3.4), so longer windows only use them when shorter ones kept them.
EXTEND_TURNS: tuple[int, ...] = (-2, -1, 0, 1, 2)
#: RibbonDP passes for the feasibility test: the smoother's defaults, then a finer last resort,
#: so that a feasible window is rarely lost to the discretisation.
FEASIBILITY_PASSES: tuple[DPSettings, ...] = (
    DPSettings(n_samples=5, n_pos=4, n_head=24, n_central=4),
    DPSettings(n_samples=7, n_pos=8, n_head=48, n_central=8),
    DPSettings(n_samples=11, n_pos=12, n_head=72, n_central=72),
    DPSettings(n_samples=15, n_pos=16, n_head=96, n_central=96),
)

#: Largest start heading offset (rad) from the first step direction (see the module doc).
START_HEADING_BAND = math.radians(30.0)
#: Start headings tried, grid heading first (the paper's ribbon conditions), then outwards.
START_HEADING_OFFSETS: tuple[float, ...] = tuple(
    s * k * START_HEADING_BAND / 3 for k in range(4) for s in ((1,) if k == 0 else (1, -1))
)

#: Window goals: ``exit`` = cross the far edge of the last cell (the paper's regime and every rho
#: up to 8); ``exit_or_undo`` = that, or cross the edge that undoes the last turn. A straight-exit
#: window that ends in a turn must finish the 60 deg turn within one cell, which is impossible for
#: rho >= 9 (the rule could never turn), while inside a path a turn at rho >= 9 is always followed
#: by its counter-turn (the grid path of a gentle curve is a zig-zag); derive_rule falls back to
#: it only when ``exit`` admits no turning rule.
GOALS: tuple[str, ...] = ("exit", "exit_or_undo")
#: Turns of the ``exit_or_undo`` derivation: no 120 deg turns (the undo edge would admit them).
UNDO_TURNS: tuple[int, ...] = (-1, 0, 1)

#: Window starts: ``centre`` = the first cell's centre with the headings of
#: :data:`START_HEADING_OFFSETS` (every rho up to 11); ``offset`` = those, then off-centre starts
#: (see the module doc), the fallback when no ``centre`` rule can turn.
STARTS: tuple[str, ...] = ("centre", "offset")
#: Lateral distances (apothems) of ``offset`` starts from the centre, along the chord: inside
#: the hexagon's chord (half-length 2/sqrt(3) = 1.15) with room for the smoother's margin.
START_LATERAL_OFFSETS: tuple[float, ...] = (0.4, 0.8)
#: Largest heading offset (rad) of an ``offset`` start: 60 deg would be parallel to the next edge.
OFFSET_HEADING_BAND = math.radians(50.0)
#: ``offset`` windows are judged with r_min larger by this fraction. Overlapping windows with
#: off-centre starts assume different poses in the cells they share; the curvature slack leaves
#: the smoother room to reconcile them. First-try certification without -> with the margin
#: (tools/feasibility_finer.py, 500 random maps; rho 15 without: 200): rho 12: 79.8 % -> 100 %,
#: 13: 97.3 % -> 99.6 %, 15: 89.0 % -> 100 %, for 1-4 % fewer instances with a path.
OFFSET_RATIO_MARGIN = 0.075
#: (goal, start) pairs in the order planner.derived_model.derive_rule tries them: the first whose
#: rule can turn wins, so every ratio keeps the most conservative test that works for it.
RULE_MODES: tuple[tuple[str, str], ...] = (("exit", "centre"), ("exit_or_undo", "centre"), ("exit_or_undo", "offset"))

Turns = tuple[int, ...]
#: A window's start pose (x, y, yaw) in the frame of ``Layout(1.0)`` with the first cell at (0, 0).
StartPose = tuple[float, float, float]


#: The grid heading from the first cell's centre: a window feasible from it is ``strict``.
GRID_HEADING_POSE: StartPose = (0.0, 0.0, 0.0)


def start_poses(start: str, first_turn: int = 0) -> list[StartPose]:
    """The start poses tried for a window (first step along +x, the direction 0 of
    planner.primitive_costs.primitive_cells) whose first turn is ``first_turn``: the centre ones
    of :data:`START_HEADING_OFFSETS` (grid heading first); then, for ``offset`` and a window that
    turns at once, off-centre ones turned towards that turn by 0 .. :data:`OFFSET_HEADING_BAND`,
    each at the :data:`START_LATERAL_OFFSETS` on the other side of the centre (module doc).
    Raises ValueError for an unknown ``start``."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    poses = [(0.0, 0.0, yaw) for yaw in START_HEADING_OFFSETS]
    if start == "offset" and first_turn != 0:
        side = 1.0 if first_turn > 0 else -1.0
        steps = round(OFFSET_HEADING_BAND / math.radians(10.0))
        for k in range(steps + 1):
            for lat in START_LATERAL_OFFSETS:
                poses.append((0.0, -side * lat, side * k * OFFSET_HEADING_BAND / steps))
    return poses


class WindowDerivationError(PlannerError):
    """No usable window rule exists for the requested ratio (``rho``) and window lengths (``n``)."""

    def __init__(self, message: str, rho: float, n: int | None = None) -> None:
        super().__init__(message)
        self.rho = rho
        self.n = n


def mirror(turns: Iterable[int]) -> Turns:
    """The window's mirror image (every turn negated)."""
    return tuple(-int(t) for t in turns)


def exit_cells(turns: Iterable[int], undo: bool = False) -> np.ndarray:
    """The window's cells plus one continuation cell (n + 1, 2): the smoother's portal into the
    extra cell is the window's far edge (straight continuation), so ``enter``-ing it is the
    ``exit`` goal. With ``undo`` the continuation undoes the window's last turn instead (the edge
    a zig-zag or a lane change leaves through)."""
    t = tuple(int(v) for v in turns)
    c = primitive_cells(t)
    step = c[-1:] - c[-2:-1]
    if undo and t and t[-1] != 0:
        d = int(np.flatnonzero(np.all(DIRECTIONS == step, axis=1))[0])
        step = DIRECTIONS[(d - t[-1]) % 6][None, :]
    return np.concatenate([c, c[-1:] + step], axis=0)


def witness(
    turns: Iterable[int], rho: float, goal: str = "exit", start: str = "centre"
) -> tuple[SmoothResult, StartPose, np.ndarray]:
    """RibbonDP on the window (unit apothem, r_min = rho) with ``goal`` (see :data:`GOALS`), trying
    the start poses of ``start`` (:data:`STARTS`) in order. Returns (result, start pose (x, y, yaw)
    in the frame of ``Layout(1.0)``, first cell at the origin, first step along +x; cells smoothed)
    of the first success, else of the last try; ``ok`` iff the window is feasible (up to the
    discretisation). Raises ValueError for an unknown goal or start."""
    if goal not in GOALS:
        raise ValueError(f"goal must be one of {GOALS}, got {goal!r}")
    t = tuple(int(v) for v in turns)
    poses = start_poses(start, t[0] if t else 0)
    options = [exit_cells(t)]
    if goal == "exit_or_undo" and t and t[-1] != 0:
        options.append(exit_cells(t, undo=True))
    layout = Layout(1.0)
    res, pose, cells = None, poses[0], options[0]
    for cells in options:
        for pose in poses:
            res = smooth(layout, cells, float(rho), start_pose=pose, passes=FEASIBILITY_PASSES)
            if res.ok:
                return res, pose, cells
    return res, pose, cells


def window_cost(res: SmoothResult, rho: float) -> float:
    """Median |kappa| x r_min of a witness inside the window's own cells (drops the pieces in the
    continuation cell: the last body arc ends on the far edge, the final piece is the straight
    extension)."""
    return float(weighted_median_abs_kappa(res.path.arcs[:-1]) * rho)


@dataclass(frozen=True)
class WindowTable:
    """The derived rule for one (rho, n): admissible windows of n cells and their costs.

    ``windows`` maps each admissible canonical turn tuple (n - 2 turns, first non-zero turn
    positive) to its cost (median |kappa| x r_min, in [0, 1], at the ratio the windows were judged
    at, :func:`feasibility_ratio`); mirror images are admissible with the same cost. ``strict`` (a subset of the windows' keys) holds the windows that are feasible
    from the grid heading itself: the first window of a path that starts at a cell centre heading
    along its first step must be one of them (planner.derived_model). ``goal`` and ``start`` name
    the feasibility test (:data:`GOALS`, :data:`STARTS`). ``closed`` says whether every (n+1)-cell
    candidate was feasible (None: not checked). ``smoother_calls`` and ``time_s`` describe the
    derivation.
    """

    rho: float
    n: int
    windows: Mapping[Turns, float]
    strict: frozenset[Turns] = frozenset()
    goal: str = "exit"
    start: str = "centre"
    version: int = DERIVATION_VERSION
    closed: bool | None = None
    smoother_calls: int = 0
    time_s: float = 0.0
    _all: frozenset[Turns] = field(init=False, repr=False, compare=False)
    _prefixes: frozenset[Turns] = field(init=False, repr=False, compare=False)
    _strict_all: frozenset[Turns] = field(init=False, repr=False, compare=False)
    _strict_prefixes: frozenset[Turns] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.n < 3:
            raise ValueError(f"windows have at least 3 cells, got n = {self.n}")
        for w in self.windows:
            if len(w) != self.n - 2 or canonical(w) != w:
                raise ValueError(f"window {w} is not a canonical turn tuple of length {self.n - 2}")
        if self.goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}, got {self.goal!r}")
        if self.start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, got {self.start!r}")
        if not set(self.strict) <= set(self.windows):
            raise ValueError("strict windows must be admissible windows")
        full = {w for w in self.windows} | {mirror(w) for w in self.windows}
        strict = {w for w in self.strict} | {mirror(w) for w in self.strict}
        object.__setattr__(self, "windows", dict(sorted(self.windows.items())))
        object.__setattr__(self, "strict", frozenset(self.strict))
        object.__setattr__(self, "_all", frozenset(full))
        object.__setattr__(self, "_prefixes", frozenset(w[:k] for w in full for k in range(len(w) + 1)))
        object.__setattr__(self, "_strict_all", frozenset(strict))
        object.__setattr__(self, "_strict_prefixes", frozenset(w[:k] for w in strict for k in range(len(w) + 1)))

    @property
    def key(self) -> tuple[float, int, int]:
        """(rho, n, version): what a cached or shipped table is stored under."""
        return (self.rho, self.n, self.version)

    @property
    def n_windows(self) -> int:
        """Number of admissible windows, mirror images counted (17 for the paper's rule)."""
        return len(self._all)

    def admits(self, turns: Iterable[int]) -> bool:
        """True for an admissible window, or (shorter) a prefix of one: the start of a path."""
        t = tuple(int(v) for v in turns)
        return t in self._all if len(t) == self.n - 2 else t in self._prefixes

    def admits_from_grid_heading(self, turns: Iterable[int]) -> bool:
        """Like :meth:`admits` for the first window of a path that starts at a cell centre heading
        along its first step: only the ``strict`` windows and their prefixes."""
        t = tuple(int(v) for v in turns)
        return t in self._strict_all if len(t) == self.n - 2 else t in self._strict_prefixes

    def cost(self, turns: Iterable[int]) -> float:
        """Cost of an admissible window of n - 2 turns; KeyError for any other."""
        t = tuple(int(v) for v in turns)
        if t not in self._all:
            raise KeyError(f"{t} is not an admissible window at rho = {self.rho:g}, n = {self.n}")
        return float(self.windows[canonical(t)])

    def admits_path(self, turns: Iterable[int]) -> bool:
        """True when every n-window of a path's turn sequence is admissible (and a path shorter
        than a window is a prefix of one)."""
        t = tuple(int(v) for v in turns)
        m = self.n - 2
        if len(t) < m:
            return self.admits(t)
        return all(t[k : k + m] in self._all for k in range(len(t) - m + 1))


def _check_rho(rho: float) -> float:
    if isinstance(rho, bool) or not isinstance(rho, (int, float, np.integer, np.floating)):
        raise ValueError(f"rho = r_min / r_c must be a number, got {rho!r}")
    r = float(rho)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"rho = r_min / r_c must be finite and > 0, got {rho!r}")
    return r


def _candidates(prev: frozenset[Turns], turns: tuple[int, ...]) -> list[Turns]:
    """Canonical windows one turn longer (appending one of ``turns``) whose two shorter
    sub-windows are both in ``prev`` (``prev`` holds mirror images too)."""
    out = set()
    for w in prev:
        for t in turns:
            cand = (*w, t)
            if cand[1:] in prev:
                out.add(canonical(cand))
    return sorted(out)


def feasibility_ratio(rho: float, start: str) -> float:
    """The r_min / r_c at which windows with ``start`` are judged: rho, or rho x (1 +
    :data:`OFFSET_RATIO_MARGIN`) for ``offset`` starts."""
    return rho * (1.0 + OFFSET_RATIO_MARGIN) if start == "offset" else rho


class _Deriver:
    """Level-by-level derivation for one rho, memoising the feasibility of every window tried."""

    def __init__(self, rho: float, goal: str = "exit", start: str = "centre") -> None:
        if goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}, got {goal!r}")
        if start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, got {start!r}")
        self.rho = rho
        self.goal = goal
        self.start = start
        self.judged_at = feasibility_ratio(rho, start)
        self.first = FIRST_TURNS if goal == "exit" else tuple(t for t in UNDO_TURNS if t >= 0)
        self.extend = EXTEND_TURNS if goal == "exit" else UNDO_TURNS
        self.calls = 0
        self.levels: list[dict[Turns, float]] = []  # levels[k]: canonical windows of k + 1 turns
        self.strict: set[Turns] = set()  # windows feasible from the grid heading (all levels)

    def _feasible(self, cands: Iterable[Turns]) -> dict[Turns, float]:
        out = {}
        for w in cands:
            self.calls += 1
            res, pose, _ = witness(w, self.judged_at, self.goal, self.start)
            if res.ok:
                out[w] = window_cost(res, self.judged_at)
                if pose == GRID_HEADING_POSE:
                    self.strict.add(w)
        return out

    def table(self, n: int, t0: float) -> WindowTable:
        """The WindowTable of n cells (computes the levels up to n - 1 turns for ``closed``)."""
        windows = self.level(n - 2)
        closed = self.is_closed(n - 2)
        strict = frozenset(w for w in windows if w in self.strict)
        return WindowTable(
            self.rho,
            n,
            windows,
            strict,
            self.goal,
            start=self.start,
            closed=closed,
            smoother_calls=self.calls,
            time_s=time.perf_counter() - t0,
        )

    @staticmethod
    def _full(level: Mapping[Turns, float]) -> frozenset[Turns]:
        return frozenset(set(level) | {mirror(w) for w in level})

    def level(self, n_turns: int) -> dict[Turns, float]:
        while len(self.levels) < n_turns:
            if not self.levels:
                cands = [(t,) for t in self.first]
            else:
                cands = _candidates(self._full(self.levels[-1]), self.extend)
            self.levels.append(self._feasible(cands))
        return self.levels[n_turns - 1]

    def is_closed(self, n_turns: int) -> bool:
        """Every candidate one turn longer is feasible (the level above is computed as a side
        effect, which a later call for n + 1 reuses)."""
        nxt = _candidates(self._full(self.level(n_turns)), self.extend)
        return len(self.level(n_turns + 1)) == len(nxt)


def check_n(n: object) -> int:
    """``n`` as an int >= 3; ValueError otherwise."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3:
        raise ValueError(f"n must be an integer >= 3, got {n!r}")
    return int(n)


def derive_windows(rho: float, n: int, goal: str = "exit", start: str = "centre") -> WindowTable:
    """Derive the admissible windows of ``n`` cells (n >= 3) at rho = r_min / r_c (r_c = apothem)
    for a window ``goal`` (:data:`GOALS`) and ``start`` (:data:`STARTS`).

    Returns a WindowTable (costs from the witnesses; ``closed`` from the (n+1)-cell level).
    Raises ValueError for a bad rho, n, goal or start.
    """
    r = _check_rho(rho)
    k = check_n(n)
    return _Deriver(r, goal, start).table(k, time.perf_counter())
