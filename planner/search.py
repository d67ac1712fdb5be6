"""The public curvature-constrained A* over lifted states (design.md section 4).

``search`` validates its inputs, builds the flat arrays, runs the numba kernel in chunks (so the
timeout is checked between chunks), and turns the outcome into a :class:`SearchResult`. Every
user-level failure is a status in the result, never an exception.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from hexgrid import DIRECTIONS, CellState, Hex, HexGrid

from .errors import PlannerError
from .heuristics import HEURISTICS, heuristic_values
from .motion_model import MotionModel, c3_model, unconstrained_model
from .primitives import PRIMITIVE_ID_OF_TRIPLE
from .results import GridPath, SearchResult, SearchTrace, Status, TraceState
from .search_kernel import (
    FLAG_CLOSED,
    FLAG_DEAD,
    FLAG_FORBIDDEN,
    FLAG_OPEN,
    N_COUNTERS,
    STATUS_BUDGET,
    STATUS_EXHAUSTED,
    STATUS_FOUND,
    STATUS_GROW,
    astar_kernel,
    trace_path,
)

MODEL_NAMES: tuple[str, ...] = ("c3", "unconstrained")

#: Expansions per kernel call between two clock checks (about 20-50 ms of work).
_CHUNK = 1 << 17
_INITIAL_HEAP = 1 << 12


class _Invalid(Exception):
    """Internal: an input problem that becomes a failure result (status, message)."""

    def __init__(self, status: Status, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


def _as_cell(value: object, what: str) -> tuple[int, int]:
    if isinstance(value, Hex):
        return int(value.q), int(value.r)
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - anything unconvertible is bad input
        arr = None
    if arr is None or arr.shape != (2,) or not np.issubdtype(arr.dtype, np.integer):
        raise _Invalid(Status.INVALID_INPUT, f"{what} must be a Hex or an integer (q, r) pair, got {value!r}")
    return int(arr[0]), int(arr[1])


def _as_direction(value: object, what: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 0 <= value < 6:
        raise _Invalid(Status.INVALID_INPUT, f"{what} must be a direction index 0..5 or None, got {value!r}")
    return int(value)


def _as_number(value: object, what: str, *, positive: bool) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _Invalid(Status.INVALID_INPUT, f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (v <= 0 if positive else v < 0):
        bound = "> 0" if positive else ">= 0"
        raise _Invalid(Status.INVALID_INPUT, f"{what} must be finite and {bound}, got {value!r}")
    return v


def _resolve_model(model: str | MotionModel, costs: str | Mapping[int, float]) -> MotionModel:
    if isinstance(model, MotionModel):
        return model
    if model == "c3":
        try:
            return c3_model(costs)
        except PlannerError as exc:
            raise _Invalid(Status.INVALID_INPUT, str(exc)) from None
    if model == "unconstrained":
        return unconstrained_model()
    raise _Invalid(
        Status.INVALID_INPUT, f"unknown model {model!r}; choose one of {', '.join(MODEL_NAMES)} or pass a MotionModel"
    )


def _check_endpoint(grid: HexGrid, cell: tuple[int, int], outside: Status, occupied: Status, what: str) -> None:
    state = int(grid.state(np.array([cell]))[0])
    if state == CellState.OUTSIDE:
        raise _Invalid(outside, f"{what} cell {cell} is outside the map")
    if state != CellState.FREE:
        raise _Invalid(occupied, f"{what} cell {cell} is {CellState(state).name.lower()}, not free")


def _directions_of(cells: np.ndarray) -> np.ndarray:
    """Step directions of a cell sequence (N+1, 2) -> (N,); raises _Invalid for non-adjacent cells."""
    steps = np.diff(cells, axis=0)
    match = np.all(steps[:, None, :] == DIRECTIONS[None, :, :], axis=2)
    if not np.all(match.any(axis=1)):
        raise _Invalid(Status.INVALID_INPUT, "forbidden window cells must be consecutive neighbours")
    return match.argmax(axis=1).astype(np.int64)


def _forbidden_states(
    grid: HexGrid, model: MotionModel, forbidden: Sequence, start: tuple[int, int], start_state: int
) -> list[int]:
    """Lifted state indices of the forbidden windows (windows no path can use are skipped)."""
    out = []
    for k, window in enumerate(forbidden):
        try:
            cells = np.asarray([_as_cell(c, "forbidden cell") for c in window], dtype=np.int64).reshape(-1, 2)
        except TypeError:
            raise _Invalid(Status.INVALID_INPUT, f"forbidden[{k}] must be a sequence of cells") from None
        if not 1 <= len(cells) <= model.history_cells:
            raise _Invalid(
                Status.INVALID_INPUT,
                f"forbidden[{k}] has {len(cells)} cells; windows have 1..{model.history_cells} (model {model.name})",
            )
        directions = _directions_of(cells)
        if len(cells) < model.history_cells:
            # a short window is the beginning of the path: it starts at the start cell
            if tuple(cells[0]) != start:
                raise _Invalid(
                    Status.INVALID_INPUT,
                    f"forbidden[{k}] is shorter than {model.history_cells} cells, so it must begin at the start {start}",
                )
            a, _ = model.run(directions, start_state)
        else:
            # a full window determines the state whatever came before it
            a, _ = model.run(directions)
        if a < 0 or not grid.in_storage(cells[-1:])[0]:
            continue
        out.append(int(grid.flat_index(cells[-1:])[0]) * model.n_states + a)
    return out


def _failure(status: Status, message: str, heuristic: str, model: str, t0: float, expansions: int = 0) -> SearchResult:
    return SearchResult(
        status=status,
        message=message,
        path=None,
        cost_total=math.inf,
        cost_cells=math.inf,
        cost_curvature=math.inf,
        expansions=expansions,
        time_s=time.perf_counter() - t0,
        heuristic=heuristic,
        model=model,
    )


def grid_path_of(cells: np.ndarray) -> GridPath:
    """The GridPath of a cell sequence (N+1, 2): directions, turns (-2..3) and per 5-cell window
    the paper's primitive ID (0 for a window that is not an admissible c3 primitive)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    steps = np.diff(cells, axis=0)
    directions = np.all(steps[:, None, :] == DIRECTIONS[None, :, :], axis=2).argmax(axis=1).astype(np.int64)
    turns = (np.diff(directions) % 6).astype(np.int64)
    turns[turns > 3] -= 6
    ids = np.zeros(max(len(turns) - 2, 0), dtype=np.int64)
    for i in range(len(ids)):
        w = turns[i : i + 3]
        if np.all(np.abs(w) <= 1):
            ids[i] = PRIMITIVE_ID_OF_TRIPLE[w[0] + 1, w[1] + 1, w[2] + 1]
    return GridPath(cells=cells, directions=directions, turns=turns, primitive_ids=ids)


def _trace(
    grid: HexGrid, flags: np.ndarray, parent: np.ndarray, n_states: int, start: tuple[int, int], goal: tuple[int, int]
) -> SearchTrace:
    """Per-cell TraceState (Table I + dead) and parent -> child arrows of every expanded state."""
    per_cell = flags.reshape(-1, n_states)
    any_open = (per_cell == FLAG_OPEN).any(axis=1)
    any_closed = (per_cell == FLAG_CLOSED).any(axis=1)
    any_dead = (per_cell == FLAG_DEAD).any(axis=1)
    shape = (grid.height + 2, grid.padded_width)
    states = np.where(grid.states == CellState.FREE, TraceState.FREE, TraceState.OCCUPIED).astype(np.uint8)
    inner = (slice(1, -1), slice(1, -1))
    # a cell with an open state is OPEN; else DEAD when all its expanded states are dead; else CLOSED
    closed = (any_closed | any_dead).reshape(shape)[inner]
    dead = (any_dead & ~any_closed).reshape(shape)[inner]
    opened = any_open.reshape(shape)[inner]
    states[closed] = TraceState.CLOSED
    states[dead] = TraceState.DEAD
    states[opened] = TraceState.OPEN
    states[start[1] - grid.r0, start[0] - grid.q0] = TraceState.START
    states[goal[1] - grid.r0, goal[0] - grid.q0] = TraceState.TARGET
    expanded = np.flatnonzero((flags == FLAG_CLOSED) | (flags == FLAG_DEAD))
    expanded = expanded[parent[expanded] >= 0]
    if len(expanded):
        child = grid.cell_of_flat(expanded // n_states)
        par = grid.cell_of_flat(parent[expanded] // n_states)
        arrows = np.stack([par, child], axis=1)
    else:
        arrows = np.zeros((0, 2, 2), dtype=np.int64)
    return SearchTrace(cell_states=states, arrows=arrows)


def search(
    grid: HexGrid,
    start: Hex | Sequence[int],
    goal: Hex | Sequence[int],
    *,
    start_direction: int | None = None,
    goal_direction: int | None = None,
    model: str | MotionModel = "c3",
    cost_table: str | Mapping[int, float] = "curvature_penalty",
    w_n: float = 1.0,
    w_kappa: float = 5.0,
    heuristic: str = "obstacle_aware",
    timeout_s: float = 10.0,
    trace: bool = False,
    forbidden: Sequence[Sequence] = (),
) -> SearchResult:
    """Minimum-cost admissible grid path from ``start`` to ``goal`` (cells, Hex or (q, r)).

    Cost ``C = sum_i (w_n + w_kappa * kappa_i)`` with kappa_i the ``cost_table`` value of the 5-cell
    window ending at step i (design.md section 4). ``start_direction`` 0..5 gives the start a
    virtual straight history in that direction; ``goal_direction`` requires the last step to go
    in that direction. ``model`` is "c3", "unconstrained" or a MotionModel (then ``cost_table`` is
    not used). ``forbidden`` lists cell windows (``model.history_cells`` cells, or fewer beginning
    at the start) whose lifted state the path must not use. ``trace`` adds a SearchTrace.

    Returns a SearchResult; status OK, START_OUTSIDE_MAP, GOAL_OUTSIDE_MAP, START_OCCUPIED,
    GOAL_OCCUPIED, NO_VALID_PATH, TIMEOUT or INVALID_INPUT. Never raises for such failures.
    """
    t0 = time.perf_counter()
    heuristic_name = heuristic if isinstance(heuristic, str) else repr(heuristic)
    model_name = model.name if isinstance(model, MotionModel) else str(model)
    try:
        if not isinstance(grid, HexGrid):
            raise _Invalid(Status.INVALID_INPUT, f"grid must be a HexGrid, got {type(grid).__name__}")
        w_n = _as_number(w_n, "w_n", positive=True)
        w_kappa = _as_number(w_kappa, "w_kappa", positive=False)
        timeout_s = _as_number(timeout_s, "timeout_s", positive=True)
        if heuristic not in HEURISTICS:
            raise _Invalid(
                Status.INVALID_INPUT, f"unknown heuristic {heuristic!r}; choose one of {', '.join(HEURISTICS)}"
            )
        mm = _resolve_model(model, cost_table)
        start_c = _as_cell(start, "start")
        goal_c = _as_cell(goal, "goal")
        start_d = _as_direction(start_direction, "start_direction")
        goal_d = _as_direction(goal_direction, "goal_direction")
        if goal_d is not None and not mm.tracks_direction:
            raise _Invalid(
                Status.INVALID_INPUT, f"model {mm.name!r} does not track directions, so it cannot honour goal_direction"
            )
        _check_endpoint(grid, start_c, Status.START_OUTSIDE_MAP, Status.START_OCCUPIED, "start")
        _check_endpoint(grid, goal_c, Status.GOAL_OUTSIDE_MAP, Status.GOAL_OCCUPIED, "goal")
        start_state = mm.start_state_with_heading(start_d)
        forbidden_states = _forbidden_states(grid, mm, forbidden, start_c, start_state)
    except _Invalid as exc:
        return _failure(exc.status, exc.message, heuristic_name, model_name, t0)

    n_states = mm.n_states
    free = grid.padded_states() == CellState.FREE
    offsets = grid.neighbour_offsets()
    h = heuristic_values(heuristic, grid, goal_c, w_n)
    start_flat = int(grid.flat_index(np.array([start_c]))[0])
    goal_flat = int(grid.flat_index(np.array([goal_c]))[0])
    step_cost = w_n + w_kappa * mm.step_kappa

    n_lifted = free.shape[0] * n_states
    # np.zeros / np.empty map lazily, so only pages the search touches cost memory
    flags = np.zeros(n_lifted, dtype=np.uint8)
    g = np.empty(n_lifted, dtype=np.float64)
    parent = np.empty(n_lifted, dtype=np.int64)
    for s in forbidden_states:
        flags[s] = FLAG_FORBIDDEN
    start_node = start_flat * n_states + start_state

    def fail(status: Status, message: str, expansions: int) -> SearchResult:
        res = _failure(status, message, heuristic_name, mm.name, t0, expansions)
        if trace:
            tr = _trace(grid, flags, parent, n_states, start_c, goal_c)
            res = dataclasses.replace(res, trace=tr)
        return res

    if flags[start_node] == FLAG_FORBIDDEN:
        return fail(Status.NO_VALID_PATH, "the start state itself is forbidden", 0)
    if not np.isfinite(h[start_flat]):
        return fail(Status.NO_VALID_PATH, f"the goal {goal_c} cannot be reached from the start {start_c}", 0)

    cap = _INITIAL_HEAP
    hf = np.empty(cap, dtype=np.float64)
    hh = np.empty(cap, dtype=np.float64)
    hc = np.empty(cap, dtype=np.int64)
    hn = np.empty(cap, dtype=np.int64)
    hf[0], hh[0], hc[0], hn[0] = h[start_flat], h[start_flat], 0, start_node
    counters = np.array([1, 1, 0, -1], dtype=np.int64)
    assert len(counters) == N_COUNTERS
    g[start_node] = 0.0
    parent[start_node] = -1
    flags[start_node] = FLAG_OPEN
    deadline = t0 + timeout_s
    goal_dir_arg = -1 if goal_d is None else goal_d
    while True:
        status = astar_kernel(
            free, offsets, mm.next_state, step_cost, mm.last_direction, h, goal_flat, goal_dir_arg,
            g, parent, flags, hf, hh, hc, hn, counters, _CHUNK,
        )  # fmt: skip
        if status == STATUS_GROW:
            cap *= 2
            hf, hh, hc, hn = (np.concatenate([a, np.empty_like(a)]) for a in (hf, hh, hc, hn))
            continue
        if status == STATUS_BUDGET and time.perf_counter() < deadline:
            continue
        break
    expansions = int(counters[2])
    if status == STATUS_BUDGET:
        return fail(Status.TIMEOUT, f"no path within the timeout of {timeout_s:g} s ({expansions} expansions)", expansions)
    if status == STATUS_EXHAUSTED:
        return fail(
            Status.NO_VALID_PATH,
            f"no admissible path from {start_c} to {goal_c} under model {mm.name} ({expansions} expansions)",
            expansions,
        )
    assert status == STATUS_FOUND

    nodes = trace_path(parent, int(counters[3]))
    cells = grid.cell_of_flat(nodes // n_states)
    path = grid_path_of(cells)
    # cost split recomputed along the path from the model tables
    _, kappa_sum = mm.run(path.directions, start_state)
    steps = len(path.directions)
    cost_cells = w_n * steps
    cost_curv = w_kappa * kappa_sum
    return SearchResult(
        status=Status.OK,
        message="ok",
        path=path,
        cost_total=cost_cells + cost_curv,
        cost_cells=cost_cells,
        cost_curvature=cost_curv,
        expansions=expansions,
        time_s=time.perf_counter() - t0,
        heuristic=heuristic_name,
        model=mm.name,
        trace=_trace(grid, flags, parent, n_states, start_c, goal_c) if trace else None,
    )
