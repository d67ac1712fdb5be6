"""The public curvature-constrained A* over lifted states (design.md section 4).

``search`` validates its inputs, builds the flat arrays, runs the numba kernel in chunks (so the
timeout is checked between chunks), and turns the outcome into a :class:`SearchResult`. Every
user-level failure is a status in the result, never an exception.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from hexgrid import CellState, Hex, HexGrid, direction_between

from .errors import PlannerError
from .heuristics import HEURISTICS, begin_heuristic
from .motion_model import MotionModel, c3_model, dominance_margins, pending_curvature, unconstrained_model
from .primitives import PRIMITIVE_ID_OF_TRIPLE
from .results import GridPath, SearchResult, SearchTrace, Status, TraceState
from .search_kernel import (
    C_BLOCKS,
    C_EXPANSIONS,
    C_GOAL,
    C_HEAP,
    C_STACK,
    C_TOP,
    C_FREE,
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
    bfs_extend,
    heuristic_value,
    fill_free,
    path_windows,
    release,
    successor_tables,
    trace_path,
)

MODEL_NAMES: tuple[str, ...] = ("c3", "unconstrained")

#: Expansions per kernel call between two clock checks (about 20-50 ms of work).
_CHUNK = 1 << 17
_INITIAL_HEAP = 1 << 14
_INITIAL_BLOCKS = 1 << 12
_LOCAL = threading.local()
#: Largest bucket ring of the bucket open list (slots = (max step cost + w_n) / quantum, rounded
#: up to a power of two); finer quanta use the heap.
_MAX_BUCKETS = 1 << 12
#: Dominators per automaton state the kernel tests (those with the smallest margins): any subset
#: is sound, and a derived model has up to ~100 per state, too many to test on every step.
_MAX_DOMINATORS = 8
_DOMINATORS: dict[tuple[bytes, bytes, bytes], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
_TABLES: dict[tuple, "_KernelTables"] = {}
_PRIMITIVE_ID_FLAT = np.asarray(PRIMITIVE_ID_OF_TRIPLE, dtype=np.int64).reshape(27)


def _workspace() -> "_Workspace":
    ws = getattr(_LOCAL, "workspace", None)
    if ws is None:
        ws = _LOCAL.workspace = _Workspace()
    return ws


class _Invalid(Exception):
    """Internal: an input problem that becomes a failure result (status, message)."""

    def __init__(self, status: Status, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


def _as_cell(value: object, what: str) -> tuple[int, int]:
    if isinstance(value, Hex):
        return int(value.q), int(value.r)
    if type(value) is tuple and len(value) == 2 and type(value[0]) is int and type(value[1]) is int:
        return value  # the common case, without an array round trip (~10 us a call)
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


def _model_key(mm: MotionModel) -> tuple[bytes, bytes, bytes]:
    """A model's identity for the caches below: its tables (some callers build a new model per
    search)."""
    return mm.next_state.tobytes(), mm.step_kappa.tobytes(), mm.last_direction.tobytes()


def _dominators(key: tuple[bytes, bytes, bytes], mm: MotionModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per automaton state its dominators for the kernel: count (A,) int32, states (A, K) int32
    and margins (A, K) float64 in step_kappa units, smallest margin first (ties by state), at most
    _MAX_DOMINATORS. Cached by the model's ``key``."""
    hit = _DOMINATORS.get(key)
    if hit is not None:
        return hit
    margins = dominance_margins(mm)
    np.fill_diagonal(margins, np.inf)  # a state does not dominate itself
    order = np.argsort(margins, axis=0, kind="stable")[:_MAX_DOMINATORS]
    chosen = np.take_along_axis(margins, order, axis=0)  # (K, A)
    count = np.isfinite(chosen).sum(axis=0).astype(np.int32)
    states = np.ascontiguousarray(order.T, dtype=np.int32)
    values = np.ascontiguousarray(np.where(np.isfinite(chosen), chosen, 0.0).T)
    if len(_DOMINATORS) >= 32:  # a bound on memory for callers that build many models
        _DOMINATORS.clear()
    _DOMINATORS[key] = (count, states, values)
    return count, states, values


class _KernelTables(NamedTuple):
    """The kernel's model inputs for one (model, w_n, w_kappa, heuristic)."""

    succ_count: np.ndarray
    succ_direction: np.ndarray
    succ_state: np.ndarray
    succ_cost: np.ndarray
    dom_count: np.ndarray
    dom_state: np.ndarray
    dom_margin: np.ndarray  # in cost units: w_kappa x dominance margin
    pending: np.ndarray  # (K, A) in cost units: w_kappa x pending_curvature (obstacle_aware)
    inv_quantum: float
    slots: int


def _kernel_tables(mm: MotionModel, w_n: float, w_kappa: float, heuristic: str) -> _KernelTables:
    """Successor, dominator and open-list tables, cached (building them cost ~0.2 ms a query)."""
    key = _model_key(mm)
    full = (key, w_n, w_kappa, heuristic)
    hit = _TABLES.get(full)
    if hit is not None:
        return hit
    succ = successor_tables(mm.next_state, w_n + w_kappa * mm.step_kappa)
    dom_count, dom_state, dom_margin = _dominators(key, mm)
    admissible = np.arange(6)[None, :] < succ[0][:, None]
    # the pending curvature sharpens only the BFS heuristic (it needs the step count to the goal)
    pending = np.zeros((1, mm.n_states))
    if heuristic == "obstacle_aware":
        least = pending_curvature(mm)
        finite = np.isfinite(least)
        pending = np.where(finite, w_kappa * np.where(finite, least, 0.0), np.inf)  # inf stays inf at w_kappa 0
    tables = _KernelTables(*succ, dom_count, dom_state, w_kappa * dom_margin, pending,
                           *open_list_quantum(heuristic, w_n, succ[3][admissible], pending))  # fmt: skip
    if len(_TABLES) >= 64:
        _TABLES.clear()
    _TABLES[full] = tables
    return tables


def open_list_quantum(
    heuristic: str, w_n: float, step_costs: np.ndarray, pending: np.ndarray | None = None
) -> tuple[float, int]:
    """(1 / q, ring slots W) for the kernel's bucket open list, or (0.0, 1) for its heap.

    Buckets need every f to be an exact multiple of q: q the largest power of two of which w_n
    (so every obstacle_aware h, w_n x steps), every admissible step cost ``step_costs`` (1-D
    float64, > 0) and every finite term of ``pending`` (the kernel's pending-curvature table,
    added to h) are whole multiples; euclidean h are not multiples of anything. W must exceed
    (max step cost + w_n + max pending) / q (the open f range) and stay <= _MAX_BUCKETS.
    """
    if heuristic != "obstacle_aware":
        return 0.0, 1
    extra = np.zeros(0) if pending is None else pending[np.isfinite(pending) & (pending > 0)]
    values = [float(v) for v in np.unique(np.concatenate([step_costs, [w_n], extra]))]
    # a float is p / 2**k exactly; its power-of-two part is 2**(trailing zeros of p - k)
    exponent = min((p & -p).bit_length() - d.bit_length() for p, d in map(float.as_integer_ratio, values))
    most_pending = float(extra.max()) if extra.size else 0.0
    span = math.ldexp(max(float(step_costs.max()), w_n) + w_n + most_pending, -exponent)
    slots = 1 << math.ceil(math.log2(span + 2.0))
    return (math.ldexp(1.0, -exponent), slots) if slots <= _MAX_BUCKETS else (0.0, 1)


def _check_endpoint(grid: HexGrid, cell: tuple[int, int], outside: Status, occupied: Status, what: str) -> None:
    row, col = cell[1] - grid.r0, cell[0] - grid.q0
    inside = 0 <= row < grid.height and 0 <= col < grid.width
    state = int(grid.states[row, col]) if inside else CellState.OUTSIDE
    if state == CellState.OUTSIDE:
        raise _Invalid(outside, f"{what} cell {cell} is outside the map")
    if state != CellState.FREE:
        raise _Invalid(occupied, f"{what} cell {cell} is {CellState(state).name.lower()}, not free")


def _directions_of(cells: np.ndarray) -> np.ndarray:
    """Step directions of a cell sequence (N+1, 2) -> (N,); raises _Invalid for non-adjacent cells."""
    try:
        return direction_between(cells[:-1], cells[1:]).astype(np.int64)
    except ValueError:
        raise _Invalid(Status.INVALID_INPUT, "forbidden window cells must be consecutive neighbours") from None


def states_after_window(model: MotionModel, directions: Sequence[int]) -> np.ndarray:
    """Every automaton state a path can be in right after the steps ``directions``, whatever came
    before (sorted, unique; empty when no state admits them). One label can have several states:
    a derived model's strict-start copy of an interior state, the state after a start heading."""
    states = np.arange(model.n_states)
    for d in directions:
        states = model.next_state[states, int(d)]
        states = states[states >= 0]
    return np.unique(states)


def _forbidden_states(
    grid: HexGrid, model: MotionModel, forbidden: Sequence, start: tuple[int, int], start_state: int
) -> list[tuple[int, int]]:
    """(flat cell, automaton state) of the forbidden windows (windows no path can use are skipped)."""
    out = []
    if isinstance(forbidden, (str, bytes)) or not isinstance(forbidden, (Sequence, np.ndarray)):
        raise _Invalid(Status.INVALID_INPUT, f"forbidden must be a sequence of cell windows, got {forbidden!r}")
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
            states = np.array([model.run(directions, start_state)[0]])
        else:
            # a full window: every state a path can be in after it, whatever came before
            states = states_after_window(model, directions)
        if not grid.in_storage(cells[-1:])[0]:
            continue
        flat = int(grid.flat_index(cells[-1:])[0])
        out.extend((flat, int(a)) for a in states if a >= 0)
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


def grid_path_of(cells: np.ndarray, directions: np.ndarray | None = None) -> GridPath:
    """The GridPath of a cell sequence (N+1, 2): directions (derived unless given, (N,) int64),
    turns (-2..3) and per 5-cell window the paper's primitive ID (0 for a window that is not an
    admissible c3 primitive). Raises ValueError for cells that are not consecutive neighbours."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if directions is None:
        directions = direction_between(cells[:-1], cells[1:])
    directions = np.ascontiguousarray(directions, dtype=np.int64)
    turns, ids = path_windows(directions, _PRIMITIVE_ID_FLAT)  # numba: this runs once per search
    return GridPath(cells=cells, directions=directions, turns=turns, primitive_ids=ids)


class _Workspace:
    """The kernel's mutable arrays, kept per thread and reused between searches.

    Fresh large arrays cost page faults (with transparent huge pages, zeroing 2 MB at a time),
    which dominated small searches on large maps, so the per-cell buffers (free mask, BFS distances,
    BFS queue, cell -> block map), the per-state pool and the heap live here. Invariant between
    searches: ``cell_block`` is all -1 and ``flags`` all 0 (``end`` restores the touched part).
    """

    _KEEP_BYTES = 256 << 20  # drop the pool after a search that made it larger than this

    def __init__(self) -> None:
        self.cells_cap = 0
        self.cell_block_all = np.empty(0, dtype=np.int32)
        self.free_all = np.empty(0, dtype=np.bool_)
        self.dist_all = np.empty(0, dtype=np.int32)
        self.queue_all = np.empty(0, dtype=np.int64)
        self._new_pool(_INITIAL_BLOCKS * 67)
        self.heap_keys = np.empty((_INITIAL_HEAP, 2), dtype=np.float64)
        self.heap_nodes = np.empty(_INITIAL_HEAP, dtype=np.int64)
        self.bucket_next = np.empty(_INITIAL_HEAP, dtype=np.int64)
        self.stack = np.empty(_INITIAL_HEAP, dtype=np.int64)
        self.f_current = np.zeros(1, dtype=np.float64)
        self.bfs_state = np.zeros(2, dtype=np.int64)
        self.counters = np.zeros(N_COUNTERS, dtype=np.int64)
        self.n_states = 1

    def _new_pool(self, entries: int) -> None:
        self.g_all = np.empty(entries, dtype=np.float64)
        self.parent_all = np.empty(entries, dtype=np.int64)
        self.flags_all = np.zeros(entries, dtype=np.uint8)
        self.block_cell_all = np.empty(entries, dtype=np.int64)  # enough blocks even for A = 1

    def begin(self, n_cells: int, n_states: int) -> None:
        """Size the buffers for a grid of ``n_cells`` padded cells and a model of ``n_states``."""
        if n_cells > self.cells_cap:
            self.cells_cap = n_cells
            self.cell_block_all = np.full(n_cells, -1, dtype=np.int32)
            self.free_all = np.empty(n_cells, dtype=np.bool_)
            self.dist_all = np.empty(n_cells, dtype=np.int32)
            self.queue_all = np.empty(n_cells, dtype=np.int64)
        self.n_cells = n_cells
        self.n_states = n_states
        self.counters[:] = 0
        self.counters[C_GOAL] = -1
        self._views()

    def _views(self) -> None:
        n = self.n_cells
        self.cell_block = self.cell_block_all[:n]
        self.free = self.free_all[:n]
        self.dist = self.dist_all[:n]
        self.queue = self.queue_all[:n]
        blocks = len(self.g_all) // self.n_states
        self.block_cell = self.block_cell_all[:blocks]
        self.g = self.g_all[: blocks * self.n_states]
        self.parent = self.parent_all[: blocks * self.n_states]
        self.flags = self.flags_all[: blocks * self.n_states]

    def end(self) -> None:
        """Restore the invariant (and drop an oversized pool)."""
        release(self.cell_block, self.block_cell, self.flags, int(self.counters[C_BLOCKS]), self.n_states)
        if self.g_all.nbytes + self.parent_all.nbytes > self._KEEP_BYTES:
            self._new_pool(_INITIAL_BLOCKS * 67)
            self.heap_keys = self.heap_keys[:_INITIAL_HEAP].copy()
            self.heap_nodes = self.heap_nodes[:_INITIAL_HEAP].copy()
            self.bucket_next = self.bucket_next[:_INITIAL_HEAP].copy()
            self.stack = self.stack[:_INITIAL_HEAP].copy()

    def state(self, flat: int, a: int) -> int:
        """Pool index of lifted state (flat, a), handing out a block for a new cell."""
        b = int(self.cell_block[flat])
        if b < 0:
            self.grow()
            b = int(self.counters[C_BLOCKS])
            self.cell_block[flat] = b
            self.block_cell[b] = flat
            self.counters[C_BLOCKS] += 1
        return b * self.n_states + a

    def push_start(self, node: int, h: float) -> None:
        """Seed the kernel's LIFO with the start state (g = 0, so f = h), the open list empty."""
        self.stack[0] = node
        self.counters[C_STACK] = 1
        self.counters[C_FREE] = -1
        self.f_current[0] = h

    def grow(self) -> None:
        """Double the heap and/or the pool when the next expansion might not fit."""
        if max(int(self.counters[C_HEAP]), int(self.counters[C_TOP])) + 6 > len(self.heap_nodes):
            self.heap_keys = np.concatenate([self.heap_keys, np.empty_like(self.heap_keys)])
            self.heap_nodes = np.concatenate([self.heap_nodes, np.empty_like(self.heap_nodes)])
            self.bucket_next = np.concatenate([self.bucket_next, np.empty_like(self.bucket_next)])
        if int(self.counters[C_STACK]) + 6 > len(self.stack):
            self.stack = np.concatenate([self.stack, np.empty_like(self.stack)])
        if int(self.counters[C_BLOCKS]) + 6 > len(self.block_cell):
            n = len(self.g_all)
            self.g_all = np.concatenate([self.g_all, np.empty(n, dtype=np.float64)])
            self.parent_all = np.concatenate([self.parent_all, np.empty(n, dtype=np.int64)])
            self.flags_all = np.concatenate([self.flags_all, np.zeros(n, dtype=np.uint8)])
            self.block_cell_all = np.concatenate([self.block_cell_all, np.empty(n, dtype=np.int64)])
            self._views()

    def trace(self, grid: HexGrid, start: tuple[int, int], goal: tuple[int, int]) -> SearchTrace:
        """Per-cell TraceState (Table I + dead) and parent -> child arrows of every expanded state."""
        n_blocks = int(self.counters[C_BLOCKS])
        per_block = self.flags[: n_blocks * self.n_states].reshape(n_blocks, self.n_states)
        cells = grid.cell_of_flat(self.block_cell[:n_blocks])
        rows, cols = cells[:, 1] - grid.r0, cells[:, 0] - grid.q0
        any_open = (per_block == FLAG_OPEN).any(axis=1)
        any_closed = (per_block == FLAG_CLOSED).any(axis=1)
        any_dead = (per_block == FLAG_DEAD).any(axis=1)
        states = np.where(grid.states == CellState.FREE, TraceState.FREE, TraceState.OCCUPIED).astype(np.uint8)
        # a cell with an open state is OPEN; else DEAD when all its expanded states are dead;
        # else CLOSED when any state was expanded
        code = np.full(n_blocks, TraceState.FREE, dtype=np.uint8)
        code[any_closed | any_dead] = TraceState.CLOSED
        code[any_dead & ~any_closed] = TraceState.DEAD
        code[any_open] = TraceState.OPEN
        touched = code != TraceState.FREE
        states[rows[touched], cols[touched]] = code[touched]
        states[start[1] - grid.r0, start[0] - grid.q0] = TraceState.START
        states[goal[1] - grid.r0, goal[0] - grid.q0] = TraceState.TARGET
        flags = self.flags[: n_blocks * self.n_states]
        expanded = np.flatnonzero((flags == FLAG_CLOSED) | (flags == FLAG_DEAD))
        expanded = expanded[self.parent[expanded] >= 0]
        child = grid.cell_of_flat(self.block_cell[expanded // self.n_states])
        par = grid.cell_of_flat(self.block_cell[self.parent[expanded] // self.n_states])
        arrows = np.stack([par, child], axis=1).reshape(-1, 2, 2)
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
    at the start) whose lifted state the path must not use (a full window: no state a path can
    be in right after it, :func:`states_after_window`). ``trace`` adds a SearchTrace.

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

    ws = _workspace()
    ws.begin((grid.height + 2) * grid.padded_width, mm.n_states)
    try:
        return _run(ws, grid, mm, start_c, goal_c, start_state, goal_d, forbidden_states, heuristic, heuristic_name,
                    w_n, w_kappa, timeout_s, trace, t0)  # fmt: skip
    finally:
        ws.end()


def _run(
    ws: _Workspace,
    grid: HexGrid,
    mm: MotionModel,
    start_c: tuple[int, int],
    goal_c: tuple[int, int],
    start_state: int,
    goal_d: int | None,
    forbidden_states: list[tuple[int, int]],
    heuristic: str,
    heuristic_name: str,
    w_n: float,
    w_kappa: float,
    timeout_s: float,
    trace: bool,
    t0: float,
) -> SearchResult:
    """The search proper on validated inputs, in the sized workspace ``ws``."""
    n_states = mm.n_states
    free, dist = ws.free, ws.dist
    fill_free(grid.states, free)
    euclid = begin_heuristic(heuristic, dist, ws.queue, free, grid, goal_c, ws.bfs_state)
    start_flat = grid.flat_of(start_c)
    goal_flat = grid.flat_of(goal_c)
    tables = _kernel_tables(mm, w_n, w_kappa, heuristic)
    dom_count = tables.dom_count
    if forbidden_states:  # a forbidden state can cut a dominator's continuation: no pruning
        dom_count = np.zeros_like(dom_count)
    bucket_head = np.full(tables.slots, -1, dtype=np.int64)
    start_node = ws.state(start_flat, start_state)
    for flat, a in forbidden_states:
        ws.flags[ws.state(flat, a)] = FLAG_FORBIDDEN

    def fail(status: Status, message: str) -> SearchResult:
        res = _failure(status, message, heuristic_name, mm.name, t0, int(ws.counters[C_EXPANSIONS]))
        return dataclasses.replace(res, trace=ws.trace(grid, start_c, goal_c)) if trace else res

    if ws.flags[start_node] == FLAG_FORBIDDEN:
        return fail(Status.NO_VALID_PATH, "the start state itself is forbidden")
    offsets = grid.neighbour_offsets()
    start_steps = bfs_extend(dist, ws.queue, offsets, ws.bfs_state, start_flat)
    if start_steps < 0:
        return fail(Status.NO_VALID_PATH, f"the goal {goal_c} cannot be reached from the start {start_c}")

    ws.g[start_node] = 0.0
    ws.parent[start_node] = -1
    ws.flags[start_node] = FLAG_OPEN
    pending = tables.pending[min(start_steps, len(tables.pending) - 1), start_state]
    ws.push_start(start_node, heuristic_value(start_flat, start_steps, w_n, euclid) + pending)
    deadline = t0 + timeout_s
    goal_dir_arg = -1 if goal_d is None else goal_d
    while True:
        status = astar_kernel(
            offsets, tables.succ_count, tables.succ_direction, tables.succ_state, tables.succ_cost,
            mm.last_direction, dom_count, tables.dom_state, tables.dom_margin, tables.pending,
            dist, ws.queue, ws.bfs_state, w_n, euclid, goal_flat, goal_dir_arg,
            ws.cell_block, ws.block_cell, ws.g, ws.parent, ws.flags, ws.heap_keys, ws.heap_nodes,
            tables.inv_quantum, bucket_head, ws.bucket_next, ws.stack,
            ws.f_current, ws.counters, _CHUNK,
        )  # fmt: skip
        if status == STATUS_GROW:
            ws.grow()
            continue
        if status == STATUS_BUDGET and time.perf_counter() < deadline:
            continue
        break
    expansions = int(ws.counters[C_EXPANSIONS])
    if status == STATUS_BUDGET:
        return fail(Status.TIMEOUT, f"no path within the timeout of {timeout_s:g} s ({expansions} expansions)")
    if status == STATUS_EXHAUSTED:
        return fail(
            Status.NO_VALID_PATH,
            f"no admissible path from {start_c} to {goal_c} under model {mm.name} ({expansions} expansions)",
        )
    assert status == STATUS_FOUND

    # the cost split is recomputed along the path from the model tables
    flat, directions, kappa_sum = trace_path(
        ws.parent, int(ws.counters[C_GOAL]), ws.block_cell, n_states, offsets, mm.step_kappa
    )
    path = grid_path_of(grid.cell_of_flat(flat), directions)
    cost_cells = w_n * len(path.directions)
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
        trace=ws.trace(grid, start_c, goal_c) if trace else None,
    )
