"""The .hexmap text format: example, round trips and malformed input naming line and column."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import CellState, HexGrid, HexmapParseError, Layout, format_hexmap, parse_hexmap

FREE, OCC, UNK, OUT = (int(s) for s in CellState)
GOOD = "type hex-axial\nr_c 0.5\nheight 2\nwidth 3\nmap\n.@#\nT?.\n"


def test_example():
    g = parse_hexmap(GOOD)
    assert (g.q0, g.r0, g.layout) == (0, 0, Layout(0.5))
    assert g.states.tolist() == [[FREE, OCC, OCC], [OCC, UNK, FREE]]
    assert format_hexmap(g) == "type hex-axial\nr_c 0.5\nheight 2\nwidth 3\nmap\n.@@\n@?.\n"
    assert parse_hexmap(GOOD + "\n\n").states.tolist() == g.states.tolist()  # trailing blank lines


@settings(max_examples=40)
@given(st.integers(1, 15), st.integers(1, 15), st.floats(0.01, 10.0), st.integers(0, 2**32 - 1))
def test_round_trip(h, w, r_c, seed):
    states = np.random.default_rng(seed).integers(0, 3, size=(h, w)).astype(np.uint8)
    g = HexGrid(Layout(r_c), 0, 0, states)
    back = parse_hexmap(format_hexmap(g))
    assert back.layout == g.layout
    np.testing.assert_array_equal(back.states, states)
    assert format_hexmap(back) == format_hexmap(g)


def test_outside_is_written_as_unknown():
    g = HexGrid(Layout(1.0), 0, 0, np.array([[OUT, FREE]], np.uint8))
    assert format_hexmap(g).splitlines()[-1] == "?."


def test_format_refuses_other_layouts():
    states = np.zeros((1, 1), np.uint8)
    for grid in (HexGrid(Layout(1.0, rotation=0.1), 0, 0, states), HexGrid(Layout(1.0), 2, 0, states),
                 HexGrid(Layout(1.0, origin=(1.0, 0.0)), 0, 0, states)):
        with pytest.raises(ValueError):
            format_hexmap(grid)


def _replace_line(n: int, text: str | None) -> str:
    lines = GOOD.splitlines()
    if text is None:
        del lines[n - 1]
    else:
        lines[n - 1] = text
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, line, column, words", [
    ("", 1, 1, "missing header line 'type'"),
    ("type hex-axial\nr_c 0.5\n", 3, 1, "missing header line 'height'"),
    (_replace_line(1, "kind hex-axial"), 1, 1, "expected 'type'"),
    (_replace_line(1, "type hex-offset"), 1, 6, "unsupported type"),
    (_replace_line(2, "r_c abc"), 2, 5, "not a number"),
    (_replace_line(2, "r_c -1"), 2, 5, "positive"),
    (_replace_line(2, "r_c nan"), 2, 5, "positive"),
    (_replace_line(2, "r_c"), 2, 5, "exactly one value"),
    (_replace_line(3, "height 2.5"), 3, 8, "positive integer"),
    (_replace_line(4, "width 0"), 4, 7, "positive integer"),
    (_replace_line(5, "map now"), 5, 5, "takes no value"),
    (_replace_line(7, "T?"), 7, 3, "expected 3 characters, found 2"),
    (_replace_line(7, "T?.."), 7, 4, "expected 3 characters, found 4"),
    (_replace_line(6, ".x#"), 6, 2, "unexpected character 'x'"),
    (_replace_line(7, None), 7, 1, "expected 2 map lines, found 1"),
    (GOOD + "...\n", 8, 1, "expected 2 map lines, found 3"),
    ("type hex-axial\nr_c 1\nheight 20000\nwidth 20000\nmap\n", 3, 1, "exceeds"),
])
def test_malformed_input_names_line_and_column(text, line, column, words):
    with pytest.raises(HexmapParseError) as exc:
        parse_hexmap(text)
    assert (exc.value.line, exc.value.column) == (line, column)
    assert words in str(exc.value) and str(exc.value).startswith(f"line {line}, column {column}: ")
