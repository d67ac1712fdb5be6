"""Motion models: the turn-history automaton that the search kernel takes as input tables.

A lifted search state is ``(cell, a)`` with ``a`` in ``[0, A)`` an automaton state that encodes
what the constraint needs of the path's past: for case c3 the last direction and the last two
turns (with "none yet" entries while the path is short). The kernel only reads the tables:

* ``next_state[a, d]`` (int32): automaton state after a step in absolute direction ``d``, or -1
  when that step is inadmissible;
* ``step_kappa[a, d]`` (float64): Table II curvature cost of the window the step completes
  (0 while the path has fewer cells than a window);
* ``last_direction[a]`` (int32): direction of the last step, -1 for "no step yet".

Models are built generically from a window length, an admissibility predicate on turn sequences
and a cost function on complete windows, so longer windows (n > 5) plug in unchanged.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidMotionModel
from .primitives import cost_table, is_admissible, primitive_id

#: An automaton state's meaning: (last direction or -1, the remembered turns, oldest first).
StateLabel = tuple[int, tuple[int, ...]]


@dataclass(frozen=True)
class MotionModel:
    """Admissible transitions and curvature costs of a turn-history automaton (see module doc).

    ``heading_states[d]`` is the state of a virtual straight history in direction d (as if the
    vehicle had arrived at the start driving straight in d); ``history_cells`` is how many trailing
    path cells determine a lifted state (4 for c3); ``labels[a]`` says what state a means.
    """

    name: str
    next_state: np.ndarray
    step_kappa: np.ndarray
    last_direction: np.ndarray
    initial_state: int
    heading_states: np.ndarray
    history_cells: int
    labels: tuple[StateLabel, ...]

    def __post_init__(self) -> None:
        ns = np.array(self.next_state, dtype=np.int32)
        sk = np.array(self.step_kappa, dtype=np.float64)
        ld = np.array(self.last_direction, dtype=np.int32)
        hs = np.array(self.heading_states, dtype=np.int32)
        if ns.ndim != 2 or ns.shape[1] != 6 or ns.shape[0] < 1:
            raise InvalidMotionModel(f"next_state must have shape (A, 6), got {ns.shape}")
        a = ns.shape[0]
        if sk.shape != (a, 6) or ld.shape != (a,) or hs.shape != (6,) or len(self.labels) != a:
            raise InvalidMotionModel("step_kappa (A,6), last_direction (A,), heading_states (6,) and labels must agree")
        if ns.min() < -1 or ns.max() >= a:
            raise InvalidMotionModel("next_state entries must be -1 or a state index")
        if not np.all(np.isfinite(sk)) or sk.min() < 0:
            raise InvalidMotionModel("step_kappa must be finite and >= 0")
        if not (0 <= self.initial_state < a) or hs.min() < 0 or hs.max() >= a:
            raise InvalidMotionModel("initial_state and heading_states must be state indices")
        if self.history_cells < 1:
            raise InvalidMotionModel("history_cells must be >= 1")
        for arr, name in ((ns, "next_state"), (sk, "step_kappa"), (ld, "last_direction"), (hs, "heading_states")):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "initial_state", int(self.initial_state))

    @property
    def n_states(self) -> int:
        """A, the number of automaton states."""
        return int(self.next_state.shape[0])

    @property
    def tracks_direction(self) -> bool:
        """True when every state reached by a step knows that step's direction (goal headings work)."""
        stepped = np.unique(self.next_state[self.next_state >= 0])
        return bool(np.all(self.last_direction[stepped] >= 0))

    def start_state_with_heading(self, direction: int | None) -> int:
        """Start state: ``initial_state`` without a heading, else the virtual straight history."""
        if direction is None:
            return self.initial_state
        d = int(direction)
        if not 0 <= d < 6:
            raise ValueError(f"direction must be 0..5, got {direction!r}")
        return int(self.heading_states[d])

    def run(self, directions: Sequence[int], state: int | None = None) -> tuple[int, float]:
        """Drive the automaton along step directions from ``state`` (default: initial).

        Returns (final state, sum of step_kappa); the state is -1 as soon as a step is inadmissible
        (the sum then covers the admissible prefix).
        """
        a = self.initial_state if state is None else int(state)
        total = 0.0
        for d in directions:
            nxt = int(self.next_state[a, int(d)])
            if nxt < 0:
                return -1, total
            total += float(self.step_kappa[a, int(d)])
            a = nxt
        return a, total


def window_model(
    name: str,
    window_turns: int,
    admissible: Callable[[tuple[int, ...]], bool],
    window_cost: Callable[[tuple[int, ...]], float],
) -> MotionModel:
    """Build the automaton of a sliding-window constraint.

    ``window_turns`` = n - 2 turns per n-cell window. A state remembers the last direction and the
    last ``window_turns - 1`` turns. A step is admissible iff ``admissible`` accepts the turn
    sequence of the window it completes (shorter at the path start, so the predicate must accept
    prefixes of its own windows); its cost is ``window_cost`` of that window when complete, else 0.
    States are numbered by (last direction, remembered turns), the no-history state first, so
    the numbering is deterministic.
    """
    if window_turns < 1:
        raise InvalidMotionModel(f"window_turns must be >= 1, got {window_turns}")
    keep = window_turns - 1
    initial: StateLabel = (-1, ())
    straight = [(d, (0,) * keep) for d in range(6)]
    index: dict[StateLabel, int] = {}
    queue: list[StateLabel] = []
    for label in [initial, *straight]:
        if label not in index:
            index[label] = len(queue)
            queue.append(label)
    rows: list[tuple[list[int], list[float]]] = []
    head = 0
    while head < len(queue):
        last, turns = queue[head]
        head += 1
        nxt_row, cost_row = [-1] * 6, [0.0] * 6
        for d in range(6):
            if last < 0:
                window: tuple[int, ...] = ()
            else:
                t = (d - last) % 6
                window = (*turns, t - 6 if t > 3 else t)
                if not admissible(window):
                    continue
            if len(window) == window_turns:
                cost = float(window_cost(window))
                cost_row[d] = cost
            label = (d, window[-keep:] if keep else ())
            if label not in index:
                index[label] = len(queue)
                queue.append(label)
            nxt_row[d] = index[label]
        rows.append((nxt_row, cost_row))
    # number states by (last direction, history): the successors of one step share the last
    # direction, so their per-state data in the kernel's pool sits in one or two cache lines
    order = sorted(range(len(queue)), key=lambda k: (queue[k][0], len(queue[k][1]), queue[k][1]))
    new_id = np.empty(len(order), dtype=np.int32)
    new_id[order] = np.arange(len(order), dtype=np.int32)
    nxt = np.array([rows[k][0] for k in order], dtype=np.int32)
    return MotionModel(
        name=name,
        next_state=np.where(nxt >= 0, new_id[np.maximum(nxt, 0)], -1).astype(np.int32),
        step_kappa=np.array([rows[k][1] for k in order], dtype=np.float64),
        last_direction=np.array([queue[k][0] for k in order], dtype=np.int32),
        initial_state=int(new_id[index[initial]]),
        heading_states=np.array([new_id[index[s]] for s in straight], dtype=np.int32),
        history_cells=window_turns + 1,
        labels=tuple(queue[k] for k in order),
    )


def c3_model(costs: str | Mapping[int, float] | np.ndarray = "curvature_penalty") -> MotionModel:
    """The paper's n = 5, case c3 model with a Table II column name, a {1..9: cost} mapping, or a
    (10,) array indexed by primitive ID (as :func:`planner.primitives.cost_table` returns)."""
    if isinstance(costs, str):
        return _c3_named(costs)
    if isinstance(costs, np.ndarray):
        table = np.asarray(costs, dtype=np.float64)
        if table.shape != (10,):
            raise InvalidMotionModel(f"cost array must have shape (10,) indexed by ID, got {table.shape}")
        table = cost_table({i: float(table[i]) for i in range(1, 10)})
    else:
        table = cost_table(costs)
    return _c3_from_costs(tuple(float(v) for v in table[1:]))


@functools.lru_cache(maxsize=16)
def _c3_named(name: str) -> MotionModel:
    # a search per call resolves its model by name: skip re-reading the table (~8 us)
    return _c3_from_costs(tuple(float(v) for v in cost_table(name)[1:]))


@functools.lru_cache(maxsize=64)
def _c3_from_costs(costs: tuple[float, ...]) -> MotionModel:
    # models are immutable (read-only arrays), so one instance per cost table can be shared
    return window_model("c3", 3, is_admissible, lambda w: costs[primitive_id(w) - 1])


def unconstrained_model() -> MotionModel:
    """The baseline: one state, any step to an adjacent free cell, zero curvature cost.

    It does not remember directions, so start headings are ignored and goal headings unsupported.
    """
    return MotionModel(
        name="unconstrained",
        next_state=np.zeros((1, 6), dtype=np.int32),
        step_kappa=np.zeros((1, 6)),
        last_direction=np.array([-1], dtype=np.int32),
        initial_state=0,
        heading_states=np.zeros(6, dtype=np.int32),
        history_cells=1,
        labels=((-1, ()),),
    )


def minimise(model: MotionModel) -> MotionModel:
    """The equivalent automaton with the fewest states (Moore partition refinement).

    Two states merge when they have the same last direction and, for every step direction, the
    same admissibility, the same curvature cost and equivalent successors; search costs and
    admissible paths are unchanged. The merged model's ``labels`` keep one representative label
    per class, and a forbidden lifted state then covers every window of its class, so the
    unminimised model stays the default for ``search``.
    """
    n = model.n_states
    ns, sk, ld = model.next_state, model.step_kappa, model.last_direction
    cls = np.unique(np.column_stack([ld, sk]), axis=0, return_inverse=True)[1].ravel()
    while True:
        succ = np.where(ns >= 0, cls[np.maximum(ns, 0)], -1)
        refined = np.unique(np.column_stack([cls, succ]), axis=0, return_inverse=True)[1].ravel()
        if refined.max() == cls.max():
            break
        cls = refined
    # number classes by their first member so the result is deterministic and ordered like model
    first = {}
    for a in range(n):
        first.setdefault(int(cls[a]), a)
    order = sorted(first, key=first.get)
    new_id = np.empty(cls.max() + 1, dtype=np.int32)
    new_id[order] = np.arange(len(order), dtype=np.int32)
    reps = [first[c] for c in order]
    nxt = ns[reps]
    return MotionModel(
        name=model.name,
        next_state=np.where(nxt >= 0, new_id[cls[np.maximum(nxt, 0)]], -1).astype(np.int32),
        step_kappa=sk[reps],
        last_direction=ld[reps],
        initial_state=int(new_id[cls[model.initial_state]]),
        heading_states=new_id[cls[model.heading_states]],
        history_cells=model.history_cells,
        labels=tuple(model.labels[a] for a in reps),
    )


def dominance_margins(model: MotionModel, max_rounds: int | None = None) -> np.ndarray:
    """D (A, A) float64, in step_kappa units: ``D[b, a]`` is the largest amount by which any
    continuation's summed step_kappa from state b can exceed the same continuation's from state a
    (0 for the empty one), inf when some continuation admissible from a is not admissible from b
    or when a continuation (possibly empty) ends in states with different last directions.

    So a lifted state (cell, a) reached at cost g is never needed when (cell, b) has been reached
    at cost g_b <= g - w_kappa * D[b, a]: every way on from (cell, a) is also a way on from
    (cell, b), at most w_kappa * D[b, a] dearer, ending with the same last direction (so goal
    headings are met alike). D is the fixpoint of D = max(base, max_d (kappa_b - kappa_a + D[b', a']))
    over the steps d admissible from a; the iteration stops after ``max_rounds`` (default
    4 * history_cells + 4) rounds, and an unconverged table (a gain that grows around a cycle)
    is returned as all inf off the diagonal, which is still an upper bound (no pruning).
    """
    ns, sk, ld = model.next_state, model.step_kappa, model.last_direction
    n = model.n_states
    rounds = 4 * model.history_cells + 4 if max_rounds is None else max_rounds
    base = np.where(ld[:, None] == ld[None, :], 0.0, np.inf)
    margins = base.copy()
    for _ in range(rounds):
        new = base.copy()
        for d in range(6):
            from_a = ns[:, d] >= 0  # columns: steps d continues a
            if not from_a.any():
                continue
            from_b = ns[:, d] >= 0
            a_idx = np.flatnonzero(from_a)
            term = np.full((n, a_idx.size), np.inf)
            b_idx = np.flatnonzero(from_b)
            term[b_idx] = (sk[b_idx, d][:, None] - sk[a_idx, d][None, :]) + margins[np.ix_(ns[b_idx, d], ns[a_idx, d])]
            new[:, a_idx] = np.maximum(new[:, a_idx], term)
        if np.array_equal(new, margins):
            return margins
        margins = new
    out = np.full((n, n), np.inf)
    np.fill_diagonal(out, 0.0)
    return out


def pending_curvature(model: MotionModel, max_steps: int = 64) -> np.ndarray:
    """T (K, A) float64, in step_kappa units: ``T[k, a]`` is the least summed step_kappa of any k
    admissible steps from state a (inf when there are none), for k = 0 .. K - 1; T[0] = 0.

    The search adds ``w_kappa * T[min(k, K - 1), a]`` to the obstacle-aware heuristic of a state
    whose cell is k BFS steps from the goal: a path on from there takes at least k steps, and its
    first k cost at least that much curvature (obstacles only remove continuations). T is
    non-decreasing in k (a longer continuation starts with a shorter one), so the heuristic stays
    admissible beyond K - 1, and consistent: T[k, a] <= kappa(a -> a') + T[k - 1, a'] for every
    step, while the next cell is at least k - 1 steps from the goal. K is where the rows stop
    changing (after a turn the cheapest continuation settles within a window), at most
    ``max_steps``.
    """
    ns, sk = model.next_state, model.step_kappa
    admissible = ns >= 0
    target = np.where(admissible, ns, 0)
    rows = [np.zeros(model.n_states)]
    while len(rows) < max_steps:
        row = np.min(np.where(admissible, sk + rows[-1][target], np.inf), axis=1)
        if np.array_equal(row, rows[-1]):
            break
        rows.append(row)
    return np.array(rows)
