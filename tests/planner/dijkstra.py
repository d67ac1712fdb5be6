"""A plain-heapq Dijkstra for the search's test oracles (each oracle brings its own state space)."""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Hashable, Iterable


def cheapest(
    start: Hashable, is_goal: Callable[[Hashable], bool], steps: Callable[[Hashable], Iterable[tuple[Hashable, float]]]
) -> float | None:
    """Least cost from ``start`` to a state with ``is_goal``, where ``steps(state)`` yields the
    (next state, step cost >= 0) pairs; None when no goal state can be reached."""
    best = {start: 0.0}
    order = itertools.count()  # states need not be comparable
    heap = [(0.0, next(order), start)]
    while heap:
        c, _, state = heapq.heappop(heap)
        if c > best[state]:
            continue
        if is_goal(state):
            return c
        for nxt, cost in steps(state):
            nc = c + cost
            if nc < best.get(nxt, math.inf):
                best[nxt] = nc
                heapq.heappush(heap, (nc, next(order), nxt))
    return None
