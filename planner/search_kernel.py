"""The numba A* kernel over flat arrays (house-style principle 7: the kernel owns arithmetic only).

A lifted state is ``(flat_cell, a)``: flat_cell in the grid's padded view, ``a`` the automaton
state of the motion model (A states). Per-state data lives in a *pool* of blocks of A entries,
one block per cell the search has touched: ``cell_block[flat_cell]`` is the block (-1 = none yet),
``block_cell[block]`` its cell, and the pool index of a state is ``block * A + a``. Blocks are
handed out in the order cells are reached, so memory is proportional to the explored region (not
to cells x A) and stays dense, which avoids page-fault storms on large maps. Per pool entry the
caller allocates ``g`` (float64), ``parent`` (int64 pool index, -1 = none) and ``flags`` (uint8,
FLAG_* below, zero-initialised).

The open list is a ring of per-f LIFO buckets when every f is a whole multiple of a power of two
(the default c3 costs with the obstacle-aware heuristic), else an array binary heap keyed by
(f, h); both are deterministic (see astar_kernel). Dominated successors are not opened (see
astar_kernel and motion_model.dominance_margins). The kernel is resumable: it returns after
``budget`` expansions, or when the open list or the pool might overflow, with all its state in
the caller's arrays, so Python can check the clock and grow arrays between calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

FLAG_UNSEEN = 0
FLAG_OPEN = 1
FLAG_CLOSED = 2
FLAG_DEAD = 3  # closed, and no admissible step to a free cell from it
FLAG_FORBIDDEN = 4  # never used (set by the caller before the search)

# dist[] entries that are not BFS distances (see bfs_begin)
DIST_PENDING = -1  # free, not reached by the lazy BFS yet
DIST_NONE = -2  # not free, or the goal cannot be reached from it

STATUS_FOUND = 0
STATUS_EXHAUSTED = 1  # open list empty: no path
STATUS_BUDGET = 2  # expansion budget of this call used up; call again
STATUS_GROW = 3  # the heap or the pool needs more room; grow it and call again

# counters[]: open-list entries (heap size), expansions, goal pool index, blocks in use, stack
# size, and for the bucket open list its entries' high-water mark and free-list head (-1 = none)
C_HEAP, C_EXPANSIONS, C_GOAL, C_BLOCKS, C_STACK, C_TOP, C_FREE = 0, 1, 2, 3, 4, 5, 6
N_COUNTERS = 7


@njit(cache=True, inline="always")
def _before(f1, h1, f2, h2):
    # bitwise, not short-circuit: the heap's child choice then compiles without a branch, and
    # its outcome is unpredictable (~15 % of a pop + push)
    return (f1 < f2) | ((f1 == f2) & (h1 < h2))


@njit(cache=True)
def heap_push(hk, hn, size, f, h, node):
    """Insert key (f, h) -> node into the heap of ``size`` entries; returns the new size.
    ``hk`` (C, 2) float64 keys (interleaved, one cache line per comparison), ``hn`` (C,) nodes."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not _before(f, h, hk[p, 0], hk[p, 1]):
            break
        hk[i, 0] = hk[p, 0]
        hk[i, 1] = hk[p, 1]
        hn[i] = hn[p]
        i = p
    hk[i, 0] = f
    hk[i, 1] = h
    hn[i] = node
    return size + 1


@njit(cache=True)
def heap_pop(hk, hn, size):
    """Remove the minimum; returns (node, new size). ``size`` must be > 0."""
    node = hn[0]
    size -= 1
    if size > 0:
        f = hk[size, 0]
        h = hk[size, 1]
        n = hn[size]
        i = 0
        while True:
            child = 2 * i + 1
            if child >= size:
                break
            if child + 1 < size:
                child += _before(hk[child + 1, 0], hk[child + 1, 1], hk[child, 0], hk[child, 1])
            cf = hk[child, 0]
            ch = hk[child, 1]
            if not _before(cf, ch, f, h):
                break
            hk[i, 0] = cf
            hk[i, 1] = ch
            hn[i] = hn[child]
            i = child
        hk[i, 0] = f
        hk[i, 1] = h
        hn[i] = n
    return node, size


@njit(cache=True, inline="always")
def _dominated(flags, gs, base, g, count, states, margins):
    """True when a state of the block at pool index ``base`` that has been reached (open, closed
    or dead: its g is the cost of a path the search keeps) dominates cost ``g`` (see
    astar_kernel)."""
    for k in range(count):
        i = base + states[k]
        if flags[i] != FLAG_UNSEEN and flags[i] <= FLAG_DEAD and gs[i] + margins[k] <= g:
            return True
    return False


@njit(cache=True)
def successor_tables(next_state, step_cost):
    """The admissible steps of every automaton state, compacted in increasing direction order.

    next_state (A, 6) int32 (-1 = inadmissible) and step_cost (A, 6) float64 -> ``count`` (A,)
    int32 and, per state, its first ``count[a]`` entries of ``direction``, ``state`` (A, 6) int32
    and ``cost`` (A, 6) float64. The kernel then loops over admissible steps only, in the same
    order as over all six directions.
    """
    n = next_state.shape[0]
    count = np.zeros(n, dtype=np.int32)
    direction = np.zeros((n, 6), dtype=np.int32)
    state = np.zeros((n, 6), dtype=np.int32)
    cost = np.zeros((n, 6), dtype=np.float64)
    for a in range(n):
        for d in range(6):
            if next_state[a, d] >= 0:
                k = count[a]
                direction[a, k] = d
                state[a, k] = next_state[a, d]
                cost[a, k] = step_cost[a, d]
                count[a] = k + 1
    return count, direction, state, cost


@njit(cache=True)
def astar_kernel(
    offsets,
    succ_count,
    succ_direction,
    succ_state,
    succ_cost,
    last_direction,
    dom_count,
    dom_state,
    dom_margin,
    pending,
    dist,
    bfs_queue,
    bfs_state,
    w_n,
    euclid,
    goal_flat,
    goal_direction,
    cell_block,
    block_cell,
    g,
    parent,
    flags,
    hk,
    hn,
    inv_quantum,
    bucket_head,
    bucket_next,
    stack,
    f_current,
    counters,
    budget,
):
    """Run A* until found, exhausted, ``budget`` more expansions, or an array is nearly full.

    offsets (6,) int64 flat neighbour offsets; succ_* the model's admissible steps per automaton
    state (:func:`successor_tables`; cost = w_n + w_kappa * step_kappa); last_direction (A,)
    int32; dom_count (A,) int32, dom_state (A, K) int32, dom_margin (A, K) float64 the dominators
    of each automaton state (below; all counts 0 turn pruning off); pending (K, A) float64 the
    curvature every path on from a state must still pay, w_kappa * motion_model.pending_curvature
    by BFS steps to the goal (obstacle_aware; one row of zeros otherwise), added to h; dist (P,)
    int32 per padded
    cell: DIST_* below or >= 0, the unit-step BFS distance to the goal, computed on demand where
    DIST_PENDING by the lazy obstacle-aware BFS (``bfs_queue``, ``bfs_state``; see ``bfs_begin``);
    the heuristic of a cell is :func:`heuristic_value` (``w_n``; ``euclid`` (5,) int64 the
    euclidean heuristic's parameters, empty for obstacle_aware); goal_direction -1 for any. cell_block
    (P,) int32; block_cell (B,) int64; g (B * A,) float64, parent (B * A,) int64, flags (B * A,)
    uint8 the pool; stack (S,) int64 the LIFO of states whose f equals ``f_current[0]``, the f of
    the last state taken from the open list (the caller seeds the start there, with its h);
    counters (N_COUNTERS,) int64 carried between calls. Returns a STATUS_* code; on FOUND the goal
    pool index is counters[C_GOAL].

    The open list is one of two, both deterministic:

    * ``inv_quantum`` == 0: the binary heap hk (C, 2) float64 keys, hn (C,) int64 nodes, keyed
      (f, h): ties in f pop the deeper state first, full ties in the heap's own order;
    * ``inv_quantum`` = 1 / q > 0, for a power of two q of which every step cost and every h is a
      whole multiple (so every f is one, exactly): a bucket queue, one LIFO list per f value.
      With a consistent heuristic whose h grows by at most w_n + max pending per step, an open f
      lies in (f_current, f_current + max step cost + w_n + max pending], so W =
      bucket_head.shape[0] (a power of two > that range / q) ring slots hold every open f
      apart; bucket_head (W,) int64 (-1 = empty), entry e holds node hn[e] and the next entry
      bucket_next[e] (C,) int64. Push and pop are
      O(1) (the heap's sift through ~16 levels was about half of the search's time); ties in f
      pop the latest state first.

    States whose f does not exceed the current minimum f go onto the LIFO instead of the heap and
    are expanded next: with a consistent heuristic their g is already final and no open state has
    a smaller f, so this is still A* (a deterministic tie-break), and it saves most heap traffic
    on straight runs, where f stays constant.

    Dominance pruning: a successor (cell, a) at cost g is not opened when a reached state
    (cell, b), b = dom_state[a, k], has g_b + dom_margin[a, k] <= g. The caller passes margins
    w_kappa * motion_model.dominance_margins (every continuation from (cell, a) is one from
    (cell, b), at most that much dearer, ending with the same last direction), so some optimal
    path survives and the search stays exact; only which of several equal-cost paths is returned
    can change. (Testing again when a state is taken from the open list pruned 2 % more states
    and cost 5 % more time.) Forbidden states break the continuation argument: the caller turns
    pruning off with them.
    """
    n_states = last_direction.shape[0]
    last_row = pending.shape[0] - 1
    heap_cap = hn.shape[0]
    buckets = inv_quantum > 0.0
    slot_mask = bucket_head.shape[0] - 1
    top = counters[C_TOP]
    free = counters[C_FREE]
    stack_cap = stack.shape[0]
    block_cap = block_cell.shape[0]
    n_stack = counters[C_STACK]
    f_cur = f_current[0]
    size = counters[C_HEAP]
    expansions = counters[C_EXPANSIONS]
    n_blocks = counters[C_BLOCKS]
    stop = expansions + budget
    status = STATUS_EXHAUSTED
    while size > 0 or n_stack > 0:
        if expansions >= stop:
            status = STATUS_BUDGET
            break
        if max(size, top) + 6 > heap_cap or n_stack + 6 > stack_cap or n_blocks + 6 > block_cap:
            status = STATUS_GROW
            break
        if n_stack > 0:
            n_stack -= 1
            node = stack[n_stack]
        elif buckets:
            level = np.int64(f_cur * inv_quantum)  # entries with f = f_cur may be left
            for _ in range(slot_mask):  # the next open f is fewer than W - 1 levels on (see above)
                if bucket_head[level & slot_mask] >= 0:
                    break
                level += 1
            if bucket_head[level & slot_mask] < 0:
                raise RuntimeError("bucket open list: no open f within its ring (inconsistent heuristic)")
            f_cur = level / inv_quantum
            slot = level & slot_mask
            e = bucket_head[slot]
            node = hn[e]
            bucket_head[slot] = bucket_next[e]
            bucket_next[e] = free
            free = e
            size -= 1
        else:
            f_cur = hk[0, 0]
            node, size = heap_pop(hk, hn, size)
        if flags[node] != FLAG_OPEN:
            continue  # a stale duplicate of a state already closed with a smaller g
        flags[node] = FLAG_CLOSED
        expansions += 1
        block = node // n_states
        a = node - block * n_states
        cell = block_cell[block]
        if cell == goal_flat and (goal_direction < 0 or last_direction[a] == goal_direction):
            counters[C_GOAL] = node
            status = STATUS_FOUND
            break
        g_node = g[node]
        has_successor = False
        for k in range(succ_count[a]):
            c2 = cell + offsets[succ_direction[a, k]]
            steps = dist[c2]
            if steps == DIST_PENDING:
                steps = bfs_extend(dist, bfs_queue, offsets, bfs_state, c2)
            if steps < 0:
                continue  # blocked, or no way on to the goal from there
            a2 = succ_state[a, k]
            hv = heuristic_value(c2, steps, w_n, euclid) + pending[min(steps, last_row), a2]
            b2 = cell_block[c2]
            n2 = b2 * n_states + a2
            fl = FLAG_UNSEEN
            if b2 >= 0:
                fl = flags[n2]
                if fl == FLAG_FORBIDDEN:
                    continue
            has_successor = True
            if fl >= FLAG_CLOSED or hv == np.inf:  # inf: the model allows no way on that long
                continue
            g2 = g_node + succ_cost[a, k]
            if fl == FLAG_OPEN and g2 >= g[n2]:
                continue
            if b2 >= 0 and _dominated(flags, g, b2 * n_states, g2, dom_count[a2], dom_state[a2], dom_margin[a2]):
                continue
            if b2 < 0:  # first visit of this cell: hand out the next block
                b2 = n_blocks
                cell_block[c2] = b2
                block_cell[b2] = c2
                n_blocks += 1
                n2 = b2 * n_states + a2
            g[n2] = g2
            parent[n2] = node
            flags[n2] = FLAG_OPEN
            f2 = g2 + hv
            if f2 <= f_cur:
                stack[n_stack] = n2
                n_stack += 1
            elif buckets:
                e = free
                if e >= 0:
                    free = bucket_next[e]
                else:
                    e = top
                    top += 1
                slot = np.int64(f2 * inv_quantum) & slot_mask
                hn[e] = n2
                bucket_next[e] = bucket_head[slot]
                bucket_head[slot] = e
                size += 1
            else:
                size = heap_push(hk, hn, size, f2, hv, n2)
        if not has_successor:
            flags[node] = FLAG_DEAD
    counters[C_HEAP] = size
    counters[C_EXPANSIONS] = expansions
    counters[C_BLOCKS] = n_blocks
    counters[C_STACK] = n_stack
    counters[C_TOP] = top
    counters[C_FREE] = free
    f_current[0] = f_cur
    return status


# The obstacle-aware heuristic is w_n x a unit-step hex BFS distance from the goal, run lazily:
# ``bfs_begin`` marks free cells DIST_PENDING and the others DIST_NONE in one int32 array, and
# ``bfs_extend`` continues the BFS until the cell asked for has its distance. The search only asks
# for the cells it touches, so on a short query most of a large map is never visited; every value
# it reads is the full BFS value, so the search is the same as with the whole array filled first.
# (Distances in one int32 array, rather than h in float64 plus a byte mask, made the BFS 1.2-1.7x
# faster.) BFS state between calls: ``state`` (2,) int64 = queue head, queue tail.


@njit(cache=True)
def bfs_begin(dist, queue, free, source, state):
    """Start the BFS from ``source`` (reached even when not free): dist (P,) int32 as above, free
    (P,) bool, queue (P,) int64."""
    for c in range(dist.shape[0]):
        dist[c] = DIST_PENDING if free[c] else DIST_NONE
    dist[source] = 0
    queue[0] = source
    state[0] = 0
    state[1] = 1


@njit(cache=True)
def bfs_extend(dist, queue, offsets, state, target):
    """Continue the BFS until ``dist[target]`` is known (``target`` < 0: to the end). Returns
    dist[target], which is set to DIST_NONE when the BFS ends without reaching it (0 for
    target < 0)."""
    head, tail = state[0], state[1]
    o0, o1, o2, o3, o4, o5 = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4], offsets[5]
    while head < tail and (target < 0 or dist[target] == DIST_PENDING):
        c = queue[head]
        head += 1
        d = dist[c] + 1
        for o in (o0, o1, o2, o3, o4, o5):
            c2 = c + o
            if dist[c2] == DIST_PENDING:
                dist[c2] = d
                queue[tail] = c2
                tail += 1
    state[0], state[1] = head, tail
    if target < 0:
        return 0
    if dist[target] == DIST_PENDING:  # the BFS is over: the goal cannot be reached from there
        dist[target] = DIST_NONE
    return dist[target]


@njit(cache=True, inline="always")
def heuristic_value(flat, steps, w_n, euclid):
    """h of padded cell ``flat`` (free, ``steps`` >= 0 its dist entry): ``w_n * steps``
    (obstacle_aware; ``euclid`` empty), or with ``euclid`` = (padded width, q0, r0, goal q,
    goal r) int64 the euclidean value, the same expression as :func:`fill_euclidean`."""
    if euclid.shape[0] == 0:
        return w_n * float(steps)
    return w_n * _euclid(flat, euclid[0], euclid[1], euclid[2], euclid[3], euclid[4])


@njit(cache=True)
def fill_obstacle_aware(out, dist, queue, free, offsets, goal_flat, w_n):
    """``w_n`` x unit-step hex BFS distance from the goal through free cells into out (P,); inf
    where the goal is unreachable. ``dist`` (P,) int32 and ``queue`` (P,) int64 are scratch.

    This equals ``w_n`` x max(BFS distance, euclidean distance) (design.md section 4) value for
    value: a path of k unit steps spans at most k, and the float euclidean distance of an offset
    k steps along an axis rounds to exactly k (tests/planner/test_search_heuristics.py checks
    both), so the maximum is always the BFS term.
    """
    state = np.empty(2, dtype=np.int64)
    bfs_begin(dist, queue, free, goal_flat, state)
    bfs_extend(dist, queue, offsets, state, -1)
    for c in range(out.shape[0]):
        out[c] = w_n * float(dist[c]) if dist[c] >= 0 else np.inf


@njit(cache=True)
def bfs_steps(free, offsets, source):
    """Unit-step hex distance from ``source`` to every padded cell through free cells (int32,
    -1 where unreachable). The source itself counts as reachable even when not free."""
    n = free.shape[0]
    dist = np.empty(n, dtype=np.int32)
    state = np.empty(2, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    bfs_begin(dist, queue, free, source, state)
    bfs_extend(dist, queue, offsets, state, -1)
    for c in range(n):
        if dist[c] < 0:
            dist[c] = -1
    return dist


@njit(cache=True)
def fill_free(states, out):
    """Padded free mask of a (height, width) CellState array into ``out`` ((height+2)*(width+2),
    bool): True exactly for FREE (0) cells; the border is False."""
    height, width = states.shape
    pw = width + 2
    out[:] = False
    for row in range(height):
        base = (row + 1) * pw + 1
        for col in range(width):
            out[base + col] = states[row, col] == 0


@njit(cache=True, inline="always")
def _euclid(flat, pw, q0, r0, goal_q, goal_r):
    row = flat // pw
    dr = float(row - 1 + r0 - goal_r)
    x = float(flat - row * pw - 1 + q0 - goal_q) + 0.5 * dr
    y = 0.8660254037844386 * dr  # sqrt(3) / 2
    return np.sqrt(x * x + y * y)


@njit(cache=True)
def fill_euclidean(out, free, width, q0, r0, goal_q, goal_r, w_n):
    """``w_n`` x centre distance to the goal in units of 2 r_c for every padded cell, into out;
    inf on cells that are not free (the kernel reads blocked cells from h)."""
    pw = width + 2
    for flat in range(out.shape[0]):
        out[flat] = w_n * _euclid(flat, pw, q0, r0, goal_q, goal_r) if free[flat] else np.inf


@njit(cache=True)
def release(cell_block, block_cell, flags, n_blocks, n_states):
    """Reset the touched part of a workspace (cell -> block map, pool flags) for reuse."""
    for b in range(n_blocks):
        cell_block[block_cell[b]] = -1
    flags[: n_blocks * n_states] = 0


@njit(cache=True)
def trace_path(parent, goal_node, block_cell, n_states, offsets, step_kappa):
    """The path to ``goal_node`` following parent pointers: (flat cells (N+1,) int64 from the
    start, step directions (N,) int64, sum of step_kappa along it, added from the start like
    MotionModel.run)."""
    length = 1
    s = goal_node
    while parent[s] >= 0:
        s = parent[s]
        length += 1
    nodes = np.empty(length, dtype=np.int64)
    s = goal_node
    for i in range(length - 1, -1, -1):
        nodes[i] = s
        s = parent[s]
    flat = np.empty(length, dtype=np.int64)
    for i in range(length):
        flat[i] = block_cell[nodes[i] // n_states]
    directions = np.empty(length - 1, dtype=np.int64)
    kappa = 0.0
    for i in range(length - 1):
        step = flat[i + 1] - flat[i]
        d = 0
        while offsets[d] != step:
            d += 1
        directions[i] = d
        kappa += step_kappa[nodes[i] % n_states, d]
    return flat, directions, kappa


@njit(cache=True)
def path_windows(directions, id_of_code):
    """Turns (N-1,) int64 in -2..3 of a path's step directions (N,) and per 5-cell window the
    primitive ID from ``id_of_code`` (27,) indexed by 9 (t0 + 1) + 3 (t1 + 1) + (t2 + 1), 0 for a
    window with a turn of more than 60 deg."""
    n = directions.shape[0]
    turns = np.empty(max(n - 1, 0), dtype=np.int64)
    for i in range(n - 1):
        t = (directions[i + 1] - directions[i]) % 6
        turns[i] = t - 6 if t > 3 else t
    ids = np.zeros(max(n - 3, 0), dtype=np.int64)
    for i in range(n - 3):
        t0, t1, t2 = turns[i], turns[i + 1], turns[i + 2]
        if abs(t0) <= 1 and abs(t1) <= 1 and abs(t2) <= 1:
            ids[i] = id_of_code[9 * t0 + 3 * t1 + t2 + 13]
    return turns, ids
