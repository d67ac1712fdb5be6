"""The .hexmap text format (design.md section 6), as text <-> HexGrid; reading files is pipeline's job.

    type hex-axial
    r_c 1.0
    height H
    width W
    map
    <H lines of exactly W characters>

Line index is r, character index is q, origin at cell (0, 0)'s centre, rotation 0.
``.`` free; ``@``, ``#``, ``T`` occupied; ``?`` unknown.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import HexmapParseError
from .grid import CellState, HexGrid
from .layout import Layout

_CHAR_STATE = {".": CellState.FREE, "@": CellState.OCCUPIED, "#": CellState.OCCUPIED,
               "T": CellState.OCCUPIED, "?": CellState.UNKNOWN}
_STATE_CHAR = {CellState.FREE: ".", CellState.OCCUPIED: "@", CellState.UNKNOWN: "?",
               CellState.OUTSIDE: "?"}
_HEADER = ("type", "r_c", "height", "width", "map")
_MAX_CELLS = 100_000_000  # refuse declared sizes that could not be allocated sensibly


def parse_hexmap(text: str) -> HexGrid:
    """Parse .hexmap text; raises HexmapParseError naming the 1-based line and column."""
    lines = text.splitlines()
    values: dict[str, str] = {}
    for i, key in enumerate(_HEADER):
        lineno = i + 1
        if i >= len(lines):
            raise HexmapParseError(f"missing header line '{key}'", lineno)
        parts = lines[i].split()
        if not parts or parts[0] != key:
            raise HexmapParseError(f"expected '{key}'", lineno)
        if key == "map":
            if len(parts) != 1:
                raise HexmapParseError("'map' takes no value", lineno, len(lines[i].split()[0]) + 2)
            continue
        if len(parts) != 2:
            raise HexmapParseError(f"'{key}' needs exactly one value", lineno, len(key) + 2)
        values[key] = parts[1]
    if values["type"] != "hex-axial":
        raise HexmapParseError(f"unsupported type {values['type']!r} (expected 'hex-axial')", 1, 6)
    try:
        r_c = float(values["r_c"])
    except ValueError:
        raise HexmapParseError(f"r_c is not a number: {values['r_c']!r}", 2, 5) from None
    if not (math.isfinite(r_c) and r_c > 0):
        raise HexmapParseError(f"r_c must be positive and finite, got {values['r_c']}", 2, 5)
    dims = {}
    for lineno, key in ((3, "height"), (4, "width")):
        raw = values[key]
        # isascii: str.isdigit() accepts digits int() rejects (superscripts such as '²')
        if not (raw.isascii() and raw.isdigit()) or int(raw) < 1:
            raise HexmapParseError(f"{key} must be a positive integer, got {raw!r}", lineno, len(key) + 2)
        dims[key] = int(raw)
    height, width = dims["height"], dims["width"]
    if height * width > _MAX_CELLS:
        raise HexmapParseError(f"declared size {width}x{height} exceeds {_MAX_CELLS} cells", 3)
    body = lines[5:]
    while len(body) > height and body[-1].strip() == "":
        body.pop()
    if len(body) != height:
        raise HexmapParseError(f"expected {height} map lines, found {len(body)}", 6 + min(len(body), height))
    states = np.empty((height, width), dtype=np.uint8)
    for r, row in enumerate(body):
        lineno = 6 + r
        if len(row) != width:
            raise HexmapParseError(f"expected {width} characters, found {len(row)}", lineno, min(len(row), width) + 1)
        for q, ch in enumerate(row):
            state = _CHAR_STATE.get(ch)
            if state is None:
                raise HexmapParseError(f"unexpected character {ch!r}", lineno, q + 1)
            states[r, q] = state
    return HexGrid(Layout(r_c), 0, 0, states)


def format_hexmap(grid: HexGrid) -> str:
    """.hexmap text of a grid; the grid must use the .hexmap layout (origin at its first cell, no rotation)."""
    lay = grid.layout
    origin = np.asarray(lay.origin) + lay.matrix @ np.array([grid.q0, grid.r0], dtype=float)
    if lay.rotation != 0.0 or not np.allclose(origin, 0.0):
        raise ValueError(".hexmap stores only unrotated grids whose first cell is at the origin")
    lut = np.array([_STATE_CHAR[CellState(v)] for v in range(4)])
    rows = ["".join(lut[row]) for row in grid.states]
    head = ["type hex-axial", f"r_c {lay.r_c!r}", f"height {grid.height}", f"width {grid.width}", "map"]
    return "\n".join(head + rows) + "\n"
