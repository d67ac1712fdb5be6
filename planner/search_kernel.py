"""The numba A* kernel over flat arrays (house-style principle 7: the kernel owns arithmetic only).

Lifted state index ``s = flat_cell * A + a`` (flat_cell in the grid's padded view, a the automaton
state of the motion model). Per lifted state the caller allocates ``g`` (float64), ``parent``
(int64, -1 = none) and ``flags`` (uint8, see the FLAG_* constants); the open list is an array
binary heap keyed by (f, h, insertion counter), so ties pop deterministically, deeper states
(smaller h) first. The kernel is resumable: it returns after ``budget`` expansions or when the
heap might overflow, with all its state in the caller's arrays, so Python can check the clock
and grow the heap between calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

FLAG_UNSEEN = 0
FLAG_OPEN = 1
FLAG_CLOSED = 2
FLAG_DEAD = 3  # closed, and no admissible step to a free cell from it
FLAG_FORBIDDEN = 4  # never used (set by the caller before the search)

STATUS_FOUND = 0
STATUS_EXHAUSTED = 1  # open list empty: no path
STATUS_BUDGET = 2  # expansion budget of this call used up; call again
STATUS_GROW = 3  # the heap needs more room; grow it and call again

# counters[]: 0 heap size, 1 insertion counter, 2 expansions, 3 goal lifted state
N_COUNTERS = 4


@njit(cache=True, inline="always")
def _less(hf, hh, hc, i, j):
    if hf[i] != hf[j]:
        return hf[i] < hf[j]
    if hh[i] != hh[j]:
        return hh[i] < hh[j]
    return hc[i] < hc[j]


@njit(cache=True, inline="always")
def _swap(hf, hh, hc, hn, i, j):
    hf[i], hf[j] = hf[j], hf[i]
    hh[i], hh[j] = hh[j], hh[i]
    hc[i], hc[j] = hc[j], hc[i]
    hn[i], hn[j] = hn[j], hn[i]


@njit(cache=True)
def heap_push(hf, hh, hc, hn, size, f, h, count, node):
    """Insert (f, h, count) -> node at position ``size``; returns the new size."""
    i = size
    hf[i] = f
    hh[i] = h
    hc[i] = count
    hn[i] = node
    while i > 0:
        p = (i - 1) >> 1
        if _less(hf, hh, hc, i, p):
            _swap(hf, hh, hc, hn, i, p)
            i = p
        else:
            break
    return size + 1


@njit(cache=True)
def heap_pop(hf, hh, hc, hn, size):
    """Remove the minimum; returns (node, new size). ``size`` must be > 0."""
    node = hn[0]
    size -= 1
    if size > 0:
        hf[0] = hf[size]
        hh[0] = hh[size]
        hc[0] = hc[size]
        hn[0] = hn[size]
        i = 0
        while True:
            left = 2 * i + 1
            if left >= size:
                break
            best = left
            right = left + 1
            if right < size and _less(hf, hh, hc, right, left):
                best = right
            if _less(hf, hh, hc, best, i):
                _swap(hf, hh, hc, hn, i, best)
                i = best
            else:
                break
    return node, size


@njit(cache=True)
def astar_kernel(
    free,
    offsets,
    next_state,
    step_cost,
    last_direction,
    h,
    goal_flat,
    goal_direction,
    g,
    parent,
    flags,
    hf,
    hh,
    hc,
    hn,
    counters,
    budget,
):
    """Run A* until found, exhausted, ``budget`` more expansions, or the heap is nearly full.

    free (P,) bool padded free mask; offsets (6,) int64 flat neighbour offsets; next_state (A, 6)
    int32; step_cost (A, 6) float64 = w_n + w_kappa * step_kappa; last_direction (A,) int32;
    h (P,) float64 heuristic (inf = cannot reach the goal); goal_direction -1 for any.
    g, parent, flags (P * A,) per lifted state; hf, hh (C,) float64, hc, hn (C,) int64 the heap;
    counters (N_COUNTERS,) int64 carried between calls. Returns a STATUS_* code; on FOUND the goal
    lifted state is in counters[3].
    """
    n_states = next_state.shape[0]
    capacity = hf.shape[0]
    size = counters[0]
    count = counters[1]
    expansions = counters[2]
    stop = expansions + budget
    status = STATUS_EXHAUSTED
    while size > 0:
        if expansions >= stop:
            status = STATUS_BUDGET
            break
        if size + 6 > capacity:
            status = STATUS_GROW
            break
        node, size = heap_pop(hf, hh, hc, hn, size)
        if flags[node] != FLAG_OPEN:
            continue  # a stale duplicate of a state already closed with a smaller g
        flags[node] = FLAG_CLOSED
        expansions += 1
        cell = node // n_states
        a = node - cell * n_states
        if cell == goal_flat and (goal_direction < 0 or last_direction[a] == goal_direction):
            counters[3] = node
            status = STATUS_FOUND
            break
        g_node = g[node]
        has_successor = False
        for d in range(6):
            a2 = next_state[a, d]
            if a2 < 0:
                continue
            c2 = cell + offsets[d]
            if not free[c2]:
                continue
            n2 = c2 * n_states + a2
            f2 = flags[n2]
            if f2 == FLAG_FORBIDDEN:
                continue
            has_successor = True
            if f2 >= FLAG_CLOSED:
                continue
            hv = h[c2]
            if hv == np.inf:
                continue
            g2 = g_node + step_cost[a, d]
            if f2 == FLAG_OPEN and g2 >= g[n2]:
                continue
            g[n2] = g2
            parent[n2] = node
            flags[n2] = FLAG_OPEN
            size = heap_push(hf, hh, hc, hn, size, g2 + hv, hv, count, n2)
            count += 1
        if not has_successor:
            flags[node] = FLAG_DEAD
    counters[0] = size
    counters[1] = count
    counters[2] = expansions
    return status


@njit(cache=True)
def bfs_steps(free, offsets, source):
    """Unit-step hex distance from ``source`` to every padded cell through free cells (int32,
    -1 where unreachable). The source itself counts as reachable even when not free."""
    n = free.shape[0]
    dist = np.full(n, -1, dtype=np.int32)
    queue = np.empty(n, dtype=np.int64)
    dist[source] = 0
    queue[0] = source
    head = 0
    tail = 1
    while head < tail:
        c = queue[head]
        head += 1
        dc = dist[c] + 1
        for d in range(6):
            c2 = c + offsets[d]
            if free[c2] and dist[c2] < 0:
                dist[c2] = dc
                queue[tail] = c2
                tail += 1
    return dist


@njit(cache=True)
def trace_path(parent, goal_node):
    """Lifted states from the start to ``goal_node`` following parent pointers (int64 array)."""
    length = 1
    s = goal_node
    while parent[s] >= 0:
        s = parent[s]
        length += 1
    out = np.empty(length, dtype=np.int64)
    s = goal_node
    for i in range(length - 1, -1, -1):
        out[i] = s
        s = parent[s]
    return out
