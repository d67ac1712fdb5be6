"""Fuzzing the .hexmap parser: whatever the text, parse_hexmap returns a grid or raises
HexmapParseError (one line, with a 1-based line and column) — never another exception."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, example, given, settings

from hexgrid import HexmapParseError, format_hexmap, parse_hexmap
from tools.fuzzing import VALID_HEXMAP, hexmap_texts, run_one


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hexmap_texts())
@example("type hex-axial\nr_c 1\nheight ²\nwidth 1\nmap\n.\n")  # str.isdigit() accepts '²', int() does not
@example("type hex-axial\nr_c 1\nheight 1\nwidth 99999999999999\nmap\n.\n")
def test_parse_hexmap_raises_only_its_own_error(text: str) -> None:
    outcome = run_one("hexmap", text, measure_memory=False)
    if outcome is None:  # accepted: it must round-trip
        assert parse_hexmap(format_hexmap(parse_hexmap(text))).states.tobytes() == parse_hexmap(text).states.tobytes()


def test_unicode_digit_height_is_a_parse_error_naming_the_line() -> None:
    with pytest.raises(HexmapParseError) as info:
        parse_hexmap("type hex-axial\nr_c 1\nheight ²\nwidth 1\nmap\n.\n")
    assert info.value.line == 3 and "height must be a positive integer" in str(info.value)


def test_valid_seed_parses() -> None:
    grid = parse_hexmap(VALID_HEXMAP)
    assert grid.states.shape == (3, 4)
