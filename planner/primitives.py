"""The paper's 5-cell motion primitives as data (design.md section 4).

A 5-cell window has 4 steps and 3 turns ``(t1, t2, t3)``, each turn in units of 60 deg
(+1 = left). Of the 27 triples over {-1, 0, +1}, the c3 rule (never two equal non-zero turns in
a row) keeps 17; up to mirroring (negating every turn) these form the paper's 9 primitive classes.
A class is written in canonical form, first non-zero turn positive, and carries the paper's
Fig. 2 ID (1..9) and its three Table II curvature costs (dimensionless, curvature x r_min).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidCostTable

#: Turns a c3 path may take, in units of 60 deg.
TURN_VALUES: tuple[int, ...] = (-1, 0, 1)


def is_admissible(turns: Sequence[int]) -> bool:
    """True when a turn sequence (any length) obeys case c3: every turn in {-1, 0, +1} and no two
    consecutive turns equal and non-zero."""
    if any(t not in TURN_VALUES for t in turns):
        return False
    return all(not (a == b and a != 0) for a, b in zip(turns, turns[1:]))


def canonical(turns: Sequence[int]) -> tuple[int, ...]:
    """The mirror-class representative: the sequence or its negation, first non-zero turn positive."""
    t = tuple(int(v) for v in turns)
    first = next((v for v in t if v != 0), 0)
    return tuple(-v for v in t) if first < 0 else t


def reverse(turns: Sequence[int]) -> tuple[int, ...]:
    """Turns of the same window driven backwards: (t1, t2, t3) -> (-t3, -t2, -t1)."""
    return tuple(-int(v) for v in reversed(turns))


#: All 27 turn triples over {-1, 0, +1}, lexicographic.
ALL_TRIPLES: tuple[tuple[int, int, int], ...] = tuple(itertools.product(TURN_VALUES, repeat=3))
#: The 17 triples case c3 admits.
ADMISSIBLE_TRIPLES: tuple[tuple[int, int, int], ...] = tuple(t for t in ALL_TRIPLES if is_admissible(t))


@dataclass(frozen=True)
class Primitive:
    """One primitive class: paper ID, canonical turns, shape name, and its Table II costs."""

    id: int
    turns: tuple[int, int, int]
    shape: str
    ribbon: float
    adapted_ribbon: float
    curvature_penalty: float

    @property
    def members(self) -> tuple[tuple[int, int, int], ...]:
        """The admissible triples of this class (the canonical one and its mirror, if different)."""
        return tuple(t for t in ADMISSIBLE_TRIPLES if canonical(t) == self.turns)


#: The paper's primitives by ID (design.md section 4 table; ribbon-and-primitives.md section 3.1).
PRIMITIVES: tuple[Primitive, ...] = (
    Primitive(1, (0, 0, 0), "straight", 0.0, 0.0, 0.0),
    Primitive(2, (0, 0, 1), "straight, turn on the last step", 0.087, 0.087, 0.1),
    Primitive(3, (0, 1, -1), "straight, then lane shift", 0.119, 0.119, 0.2),
    Primitive(4, (1, -1, 0), "lane shift, then straight", 0.195, 0.119, 0.2),
    Primitive(5, (0, 1, 0), "60 deg turn in the middle", 0.429, 0.429, 1.0),
    Primitive(6, (1, -1, 1), "zig-zag (straight line 30 deg off the axis)", 0.109, 0.0, 0.0),
    Primitive(7, (1, 0, -1), "wide S", 0.429, 0.429, 1.0),
    Primitive(8, (1, 0, 0), "turn on the first step", 0.507, 0.087, 0.1),
    Primitive(9, (1, 0, 1), "120 deg over 5 cells", 0.915, 0.915, 1.0),
)

#: Pairs of IDs that are the same window driven in opposite directions (the paper's 8->2, 4->3).
REVERSAL_PAIRS: tuple[tuple[int, int], ...] = ((2, 8), (3, 4))

#: Names of the built-in Table II columns.
COST_TABLE_NAMES: tuple[str, ...] = ("ribbon", "adapted_ribbon", "curvature_penalty")
#: The cost table computed by our own smoother (planner.primitive_costs).
COMPUTED_TABLE_NAME = "computed"

_ID_OF_CANONICAL = {p.turns: p.id for p in PRIMITIVES}

#: Paper ID of each turn triple, indexed ``[t1 + 1, t2 + 1, t3 + 1]``; 0 for inadmissible triples.
PRIMITIVE_ID_OF_TRIPLE = np.zeros((3, 3, 3), dtype=np.int8)
for _t in ADMISSIBLE_TRIPLES:
    PRIMITIVE_ID_OF_TRIPLE[_t[0] + 1, _t[1] + 1, _t[2] + 1] = _ID_OF_CANONICAL[canonical(_t)]
PRIMITIVE_ID_OF_TRIPLE.setflags(write=False)


def primitive_id(turns: Sequence[int]) -> int:
    """Paper ID 1..9 of an admissible turn triple; raises ValueError for any other sequence."""
    t = tuple(int(v) for v in turns)
    if len(t) != 3 or not is_admissible(t):
        raise ValueError(f"{t} is not an admissible 5-cell window (3 turns, case c3)")
    return _ID_OF_CANONICAL[canonical(t)]


def cost_table(spec: str | Mapping[int, float]) -> np.ndarray:
    """Curvature cost per primitive ID as a float64 array of shape (10,) indexed by ID.

    ``spec`` is a Table II column name (``ribbon``, ``adapted_ribbon``, ``curvature_penalty``),
    ``computed`` (our smoother's medians, planner.primitive_costs) or
    a user mapping ``{1: c1, ..., 9: c9}`` (keys may be ints or digit strings, as TOML gives them).
    Entry 0 is NaN (no primitive has ID 0). Raises InvalidCostTable naming the problem: unknown
    name, missing or extra IDs, non-numeric, non-finite or negative costs.
    """
    table = np.full(10, np.nan)
    if isinstance(spec, str) and spec == COMPUTED_TABLE_NAME:
        # costs measured with our own ribbon smoother (planner.primitive_costs); imported lazily
        # because the smoother depends on this module
        from .primitive_costs import computed_cost_table

        spec = computed_cost_table()
    if isinstance(spec, str):
        if spec not in COST_TABLE_NAMES:
            raise InvalidCostTable(
                f"unknown cost table {spec!r}; choose one of {', '.join(COST_TABLE_NAMES)}, {COMPUTED_TABLE_NAME} "
                "or give a mapping of the 9 primitive IDs to costs",
                key=spec,
            )
        for p in PRIMITIVES:
            table[p.id] = getattr(p, spec)
        return table
    if not isinstance(spec, Mapping):
        raise InvalidCostTable(
            f"cost table must be a name or a mapping {{1..9: cost}}, got {type(spec).__name__}"
        )
    given: dict[int, object] = {}
    for key, value in spec.items():
        try:
            ident = int(key)
        except (TypeError, ValueError):
            raise InvalidCostTable(f"cost table key {key!r} is not a primitive ID 1..9", key=key) from None
        if isinstance(key, bool) or str(ident) != str(key).strip() or not 1 <= ident <= 9:
            raise InvalidCostTable(f"cost table key {key!r} is not a primitive ID 1..9", key=key)
        if ident in given:
            raise InvalidCostTable(f"primitive ID {ident} is given twice in the cost table", key=key)
        given[ident] = value
    missing = [i for i in range(1, 10) if i not in given]
    if missing:
        raise InvalidCostTable(
            f"cost table is missing primitive ID(s) {', '.join(map(str, missing))}; all 9 are required",
            key=missing[0],
        )
    for ident, value in sorted(given.items()):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidCostTable(f"cost of primitive {ident} must be a number, got {value!r}", key=ident)
        v = float(value)
        if not math.isfinite(v):
            raise InvalidCostTable(f"cost of primitive {ident} must be finite, got {v}", key=ident)
        if v < 0:
            raise InvalidCostTable(f"cost of primitive {ident} must be >= 0, got {v}", key=ident)
        table[ident] = v
    return table


def _format_turns(turns: tuple[int, ...]) -> str:
    return "(" + ",".join(f"{t:+d}" if t else "0" for t in turns) + ")"


def format_primitive_table(extra_columns: Mapping[str, Sequence[float]] | None = None) -> str:
    """The primitive table as aligned text, one row per ID (what ``hexpath primitives`` prints).

    Columns: ID, canonical turns, shape, the three Table II columns, then each ``extra_columns``
    entry (name -> 9 values in ID order 1..9, e.g. costs computed by the smoother). Raises
    ValueError when an extra column does not have 9 values.
    """
    extra = dict(extra_columns or {})
    for name, values in extra.items():
        if len(values) != 9:
            raise ValueError(f"extra column {name!r} needs 9 values (IDs 1..9), got {len(values)}")
    header = ["ID", "turns", "shape", *COST_TABLE_NAMES, *extra]
    rows = []
    for i, p in enumerate(PRIMITIVES):
        cols = [str(p.id), _format_turns(p.turns), p.shape]
        cols += [f"{getattr(p, name):.3f}" for name in COST_TABLE_NAMES]
        cols += [f"{float(values[i]):.3f}" for values in extra.values()]
        rows.append(cols)
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    numeric = {0} | set(range(3, len(header)))

    def line(cells: list[str]) -> str:
        out = [c.rjust(w) if k in numeric else c.ljust(w) for k, (c, w) in enumerate(zip(cells, widths))]
        return "  ".join(out).rstrip()

    sep = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), sep, *(line(r) for r in rows)]) + "\n"
