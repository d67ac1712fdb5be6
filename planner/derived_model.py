"""Motion models from derived windows, automaton minimisation and ``model = "auto"`` (issue 10).

A derived rule (planner.windows.WindowTable, n cells) becomes a turn-history automaton with
motion_model's generic builder (state = last direction + last n - 3 turns); many histories are
equivalent (they admit the same futures at the same costs), so the automaton is minimised with
planner.motion_model.minimise (Moore partition refinement), which keeps the language and costs.

``model = "auto"`` resolves by rho = r_min / r_c: the paper's c3 model up to
:data:`planner.primitive_costs.C3_RATIO`, a derived model above it (shipped table of
planner.derived_tables when there is one, else derived in-process, or from a caller-supplied
table, e.g. pipeline.window_cache's disk cache).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping

import numpy as np

from .derived_tables import SHIPPED_TABLES
from .motion_model import MotionModel, c3_model, minimise, window_model
from .primitive_costs import C3_RATIO
from .windows import (
    DERIVATION_VERSION,
    MAX_WINDOW_CELLS,
    MIN_WINDOW_CELLS,
    PERIOD3_RATIO,
    PERIOD3_WINDOW_CELLS,
    RULE_MODES,
    WindowDerivationError,
    WindowTable,
    _Deriver,
    _check_rho,
    check_n,
)


#: Largest r_min / r_c with a shipped (tested) table: what configuration should accept for "auto".
AUTO_RATIO_LIMIT: float = max((k[0] for k in SHIPPED_TABLES), default=C3_RATIO)


def table_model(table: WindowTable, *, minimal: bool = True) -> MotionModel:
    """The motion model of a derived rule (state = last direction + last n - 3 turns), minimised
    unless ``minimal`` is False. Step costs are the windows' median |kappa| x r_min.

    A path that starts at a cell centre without a heading (``initial_state``, heading along the
    first step) must begin with a window feasible from the grid heading (``table.strict``); a
    path with a start heading d (``heading_states[d]``) is treated as if it had just stepped in
    direction d, so its first window (including that virtual step) must be strict too. A virtual
    straight history (c3's choice) would let the first step turn as if the vehicle had been
    crossing the start cell 30 deg off the grid, which fails at large rho. Later windows follow the
    interior rule, whose windows allow the first cell to be crossed up to 30 deg off the step
    direction (planner.windows).
    """
    name = f"derived(rho={table.rho:g},n={table.n})"
    model = _with_strict_start(window_model(name, table.n - 2, table.admits, table.cost), table)
    return minimise(model) if minimal else model


def _with_strict_start(model: MotionModel, table: WindowTable) -> MotionModel:
    """``model`` with the path-start windows checked by ``table.admits_from_grid_heading``.

    In motion_model's automaton the states reached from the initial state by fewer than n - 2
    steps only occur at the path start; the states reached by exactly n - 2 steps (full history)
    coincide with interior states. Those are copied, and the copies, which complete the path's
    first window, keep only the transitions the strict rule admits; the start-phase states keep
    only strict prefixes.
    """
    ns = model.next_state.copy()
    sk = model.step_kappa.copy()
    keep = table.n - 3
    labels = list(model.labels)
    last_dir = list(model.last_direction)
    copies: dict[int, int] = {}
    rows_ns, rows_sk = [], []
    for a, (last, turns) in enumerate(model.labels):
        if last < 0 or len(turns) >= keep:
            continue
        for d in range(6):
            b = int(ns[a, d])
            if b < 0:
                continue
            t = (d - last) % 6
            window = (*turns, t - 6 if t > 3 else t)
            if not table.admits_from_grid_heading(window):
                ns[a, d] = -1
                sk[a, d] = 0.0
            elif len(window) == keep:
                # b has a full history: route the start through a strict copy of it
                if b not in copies:
                    copies[b] = len(labels) + len(copies)
                    row_ns, row_sk = model.next_state[b].copy(), model.step_kappa[b].copy()
                    bl, bt = model.labels[b]
                    for e in range(6):
                        te = (e - bl) % 6
                        if row_ns[e] >= 0 and not table.admits_from_grid_heading((*bt, te - 6 if te > 3 else te)):
                            row_ns[e], row_sk[e] = -1, 0.0
                    rows_ns.append(row_ns)
                    rows_sk.append(row_sk)
                ns[a, d] = copies[b]
    for b in copies:
        labels.append(model.labels[b])
        last_dir.append(int(model.last_direction[b]))
    return MotionModel(
        name=model.name,
        next_state=np.concatenate([ns, np.array(rows_ns, dtype=np.int32).reshape(-1, 6)]),
        step_kappa=np.concatenate([sk, np.array(rows_sk, dtype=np.float64).reshape(-1, 6)]),
        last_direction=np.array(last_dir, dtype=np.int32),
        initial_state=model.initial_state,
        # a start heading d: as if the path had just stepped in direction d (its first window is strict)
        heading_states=ns[model.initial_state].astype(np.int32),
        history_cells=model.history_cells,
        labels=tuple(labels),
    )


def can_turn(model: MotionModel) -> bool:
    """True when the automaton can leave a straight run in direction 0 and reach a straight run in
    direction 1 (by symmetry: turn any way, any number of times). A rule that cannot is useless.
    A straight run is the state after ``history_cells`` straight steps from the initial state."""
    runs = [model.run([d] * model.history_cells)[0] for d in (0, 1)]
    if min(runs) < 0:
        return False
    target = runs[1]
    seen = {runs[0]}
    todo = list(seen)
    while todo:
        s = todo.pop()
        for t in model.next_state[s]:
            t = int(t)
            if t >= 0 and t not in seen:
                if t == target:
                    return True
                seen.add(t)
                todo.append(t)
    return False


def derive_rule(rho: float, n: int | None = None, *, max_cells: int = MAX_WINDOW_CELLS) -> WindowTable:
    """The derived rule at rho: for the given ``n``, or the smallest n in
    [MIN_WINDOW_CELLS (PERIOD3_WINDOW_CELLS when rho > PERIOD3_RATIO), max_cells] whose rule can turn (:func:`can_turn`) and is closed (every
    (n+1)-cell candidate feasible); when none is closed, the largest n that can turn. The
    feasibility test is the first of planner.windows.RULE_MODES (goal, start) that gives a rule
    that can turn: ``exit`` from the centre, else ``exit_or_undo``, else ``exit_or_undo`` with
    ``offset`` starts.

    Raises WindowDerivationError when no n up to ``max_cells`` gives a rule that can turn (rho too
    large for this derivation) and ValueError for a bad rho or n.
    """
    r = _check_rho(rho)
    t0 = time.perf_counter()
    if n is not None:
        k = check_n(n)
        for goal, start in RULE_MODES:
            tab = _Deriver(r, goal, start).table(k, t0)
            if can_turn(table_model(tab)):
                return tab
        raise WindowDerivationError(
            f"at r_min/r_c = {r:g} the derived {k}-cell windows admit no turn (only straight paths)", r, k
        )
    first = PERIOD3_WINDOW_CELLS if r > PERIOD3_RATIO else MIN_WINDOW_CELLS
    for goal, start in RULE_MODES:
        der = _Deriver(r, goal, start)
        best = None
        for k in range(min(first, max_cells), max_cells + 1):
            tab = der.table(k, t0)
            if can_turn(table_model(tab)):
                best = tab
                if tab.closed:
                    return tab
        if best is not None:
            return best
    raise WindowDerivationError(
        f"r_min/r_c = {r:g} is too large: no derived window rule of {MIN_WINDOW_CELLS}..{max_cells} cells "
        "admits a turn (only straight paths); use larger cells (grid.r_c >= r_min / "
        f"{AUTO_RATIO_LIMIT:g})",
        r,
        max_cells,
    )


def shipped_table(rho: float) -> WindowTable | None:
    """The shipped table for exactly this rho (current derivation version), or None."""
    for (r, n, version), data in SHIPPED_TABLES.items():
        if version == DERIVATION_VERSION and abs(r - rho) <= 1e-9 * max(1.0, rho):
            return WindowTable(
                r,
                n,
                dict(data["windows"]),
                frozenset(data["strict"]),
                data["goal"],
                start=data["start"],
                closed=data["closed"],
            )
    return None


@functools.lru_cache(maxsize=16)
def _derived_model(rho: float) -> MotionModel:
    tab = shipped_table(rho) or derive_rule(rho)
    return table_model(tab)


def auto_model(
    rho: float,
    *,
    costs: str | Mapping[int, float] = "curvature_penalty",
    table_source: Callable[[float], WindowTable] | None = None,
) -> MotionModel:
    """``model = "auto"``: the paper's c3 model (with cost table ``costs``) when rho <= 3.329, else
    the minimised model of the derived rule (shipped table, ``table_source(rho)`` when given, e.g.
    a disk cache, or derived now). Raises WindowDerivationError when rho is too large and
    ValueError for a bad rho."""
    r = _check_rho(rho)
    if r <= C3_RATIO:
        return c3_model(costs)
    if table_source is not None and shipped_table(r) is None:
        return table_model(table_source(r))
    return _derived_model(r)
