"""Primitive enumeration, IDs and cost tables (design.md section 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import PRIMITIVES, cost_table, format_primitive_table
from planner.errors import InvalidCostTable
from planner.primitives import (
    ADMISSIBLE_TRIPLES,
    ALL_TRIPLES,
    COST_TABLE_NAMES,
    PRIMITIVE_ID_OF_TRIPLE,
    REVERSAL_PAIRS,
    canonical,
    is_admissible,
    primitive_id,
    reverse,
)

# Table II of the paper, typed in again here (ID -> ribbon, adapted, curvature penalty).
TABLE_II = {
    1: (0.0, 0.0, 0.0),
    2: (0.087, 0.087, 0.1),
    3: (0.119, 0.119, 0.2),
    4: (0.195, 0.119, 0.2),
    5: (0.429, 0.429, 1.0),
    6: (0.109, 0.0, 0.0),
    7: (0.429, 0.429, 1.0),
    8: (0.507, 0.087, 0.1),
    9: (0.915, 0.915, 1.0),
}


def test_counts_27_17_9():
    assert len(ALL_TRIPLES) == 27
    assert len(set(ALL_TRIPLES)) == 27
    assert len(ADMISSIBLE_TRIPLES) == 17
    assert len({canonical(t) for t in ADMISSIBLE_TRIPLES}) == 9
    assert len(PRIMITIVES) == 9
    assert sum(len(p.members) for p in PRIMITIVES) == 17


def test_forbidden_triples_are_exactly_the_equal_nonzero_pairs():
    bad = [t for t in ALL_TRIPLES if not is_admissible(t)]
    assert len(bad) == 10
    for t in bad:
        assert (t[0] == t[1] != 0) or (t[1] == t[2] != 0)
    assert not is_admissible((2, 0, 0)) and not is_admissible((0, 3))
    assert is_admissible(()) and is_admissible((1,)) and not is_admissible((1, 1))


def test_ids_match_the_design_table():
    expected = {
        (0, 0, 0): 1, (0, 0, 1): 2, (0, 1, -1): 3, (1, -1, 0): 4, (0, 1, 0): 5,
        (1, -1, 1): 6, (1, 0, -1): 7, (1, 0, 0): 8, (1, 0, 1): 9,
    }  # fmt: skip
    assert {p.turns: p.id for p in PRIMITIVES} == expected
    assert [p.id for p in PRIMITIVES] == list(range(1, 10))
    for turns, ident in expected.items():
        assert primitive_id(turns) == ident
        assert primitive_id(tuple(-t for t in turns)) == ident  # mirror shares the ID
        assert canonical(turns) == turns


def test_id_lookup_array_agrees_with_function():
    for t in ALL_TRIPLES:
        v = int(PRIMITIVE_ID_OF_TRIPLE[t[0] + 1, t[1] + 1, t[2] + 1])
        if is_admissible(t):
            assert v == primitive_id(t)
        else:
            assert v == 0
            with pytest.raises(ValueError):
                primitive_id(t)


def test_reversal_pairs():
    changed = set()
    for p in PRIMITIVES:
        r = primitive_id(reverse(p.turns))
        if r != p.id:
            changed.add(tuple(sorted((p.id, r))))
    assert changed == set(REVERSAL_PAIRS) == {(2, 8), (3, 4)}
    assert reverse((1, -1, 0)) == (0, 1, -1)


@pytest.mark.parametrize("k, name", list(enumerate(COST_TABLE_NAMES)))
def test_named_tables_are_table_ii(k, name):
    t = cost_table(name)
    assert t.shape == (10,) and t.dtype == np.float64
    assert math.isnan(t[0])
    assert [t[i] for i in range(1, 10)] == [TABLE_II[i][k] for i in range(1, 10)]


def test_adapted_ribbon_is_ribbon_with_reversals_and_zigzag_adapted():
    rib, ada = cost_table("ribbon"), cost_table("adapted_ribbon")
    assert ada[8] == rib[2] and ada[4] == rib[3] and ada[6] == rib[1] == 0.0
    for i in (1, 2, 3, 5, 7, 9):
        assert ada[i] == rib[i]


def test_user_table_accepts_ints_and_digit_strings():
    t = cost_table({str(i): i / 10 for i in range(1, 10)})
    assert t[1:].tolist() == [i / 10 for i in range(1, 10)]
    t = cost_table({i: 1 for i in range(1, 10)})
    assert t[1:].tolist() == [1.0] * 9


@pytest.mark.parametrize(
    "spec, fragment",
    [
        ("bogus", "unknown cost table 'bogus'"),
        ({i: 0.1 for i in range(1, 9)}, "missing primitive ID(s) 9"),
        ({**{i: 0.1 for i in range(1, 10)}, 10: 0.2}, "key 10 is not a primitive ID"),
        ({**{i: 0.1 for i in range(1, 10)}, "x": 0.2}, "key 'x' is not a primitive ID"),
        ({**{i: 0.1 for i in range(2, 10)}, 1: -0.5}, "primitive 1 must be >= 0"),
        ({**{i: 0.1 for i in range(1, 9)}, 9: math.inf}, "primitive 9 must be finite"),
        ({**{i: 0.1 for i in range(1, 9)}, 9: math.nan}, "primitive 9 must be finite"),
        ({**{i: 0.1 for i in range(1, 9)}, 9: "0.5"}, "primitive 9 must be a number"),
        ({**{i: 0.1 for i in range(2, 10)}, 1: 0.1, "1": 0.2}, "ID 1 is given twice"),
        (3.0, "must be a name or a mapping"),
    ],
)
def test_bad_user_tables_name_the_problem(spec, fragment):
    with pytest.raises(InvalidCostTable) as exc:
        cost_table(spec)
    assert fragment in str(exc.value)


def test_format_primitive_table():
    text = format_primitive_table()
    lines = text.splitlines()
    assert lines[0].split()[:2] == ["ID", "turns"]
    for name in COST_TABLE_NAMES:
        assert name in lines[0]
    assert len(lines) == 2 + 9
    assert lines[2].split()[:2] == ["1", "(0,0,0)"]
    assert "(+1,0,+1)" in lines[10] and "0.915" in lines[10]
    extra = format_primitive_table({"smoother": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]})
    assert extra.splitlines()[0].rstrip().endswith("smoother")
    assert extra.splitlines()[10].rstrip().endswith("0.800")
    with pytest.raises(ValueError, match="needs 9 values"):
        format_primitive_table({"x": [1.0]})
