"""A structural pre-check of MCAP files, run before a third-party reader trusts their declared sizes.

rosbags' MCAP reader reads each record with ``file.read(declared_length)``; CPython allocates the
declared length up front, so one corrupted length field (e.g. ``2**34``) allocates 16 GiB before
the read comes back short. :func:`check_mcap` walks the top-level records (opcode u8, length u64)
with seeks only, and rejects — as one-line :class:`~pipeline.errors.CorruptLog` — any record
longer than what is left of the file, a chunk that declares more than :data:`MAX_CHUNK_BYTES`
uncompressed, and a footer whose summary offset is not a record start. Cost: one 9-byte read and
one seek per top-level record (a chunk holds many messages), no message data is read.

It also reports where the readable prefix ends (:class:`McapLayout`), and
:func:`write_readable_prefix` copies that prefix into a new, well-formed file (``hexpath plan
--recover``).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from .errors import CorruptLog

__all__ = ["MAX_CHUNK_BYTES", "MCAP_MAGIC", "McapLayout", "check_mcap", "scan_mcap", "write_readable_prefix"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Largest uncompressed chunk accepted (writers use ~1 MiB; rosbags decompresses a chunk at once).
MAX_CHUNK_BYTES = 1 << 30

_OP_FOOTER, _OP_CHUNK, _OP_DATA_END = 0x02, 0x06, 0x0F
_HEAD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")


@dataclass(frozen=True)
class McapLayout:
    """Top-level structure of an MCAP file.

    ``complete_end``: byte offset just past the last complete record (the readable prefix);
    ``chunks``: complete chunk records; ``footer``: the file ends with a footer and its magic;
    ``error``: why the walk stopped early (None for a well-formed file).
    """

    size: int
    complete_end: int
    chunks: int
    footer: bool
    error: str | None


def scan_mcap(path: str | Path) -> McapLayout:
    """Walk the top-level records of ``path`` (see the module doc); never raises for content."""
    path = Path(path)
    size = os.path.getsize(path)
    chunks = 0
    with open(path, "rb") as f:
        if f.read(8) != MCAP_MAGIC:
            return McapLayout(size, 0, 0, False, "not an MCAP file (bad magic)")
        pos = 8
        starts: set[int] = set()
        while True:
            head = f.read(_HEAD.size)
            if len(head) < _HEAD.size:
                what = "no footer" if not head else f"a record header cut at offset {pos}"
                return McapLayout(size, pos, chunks, False, f"truncated: {what}")
            op, length = _HEAD.unpack(head)
            body = pos + _HEAD.size
            if length > size - body:
                return McapLayout(
                    size, pos, chunks, False,
                    f"record at offset {pos} (opcode 0x{op:02x}) declares {length} bytes, only {size - body} remain",
                )
            if op == _OP_CHUNK:
                fixed = f.read(_CHUNK_HEAD.size)
                if len(fixed) == _CHUNK_HEAD.size and length >= _CHUNK_HEAD.size:
                    uncompressed = _CHUNK_HEAD.unpack(fixed)[2]
                    if uncompressed > MAX_CHUNK_BYTES:
                        return McapLayout(size, pos, chunks, False,
                                          f"chunk at offset {pos} declares {uncompressed} uncompressed bytes "
                                          f"(limit {MAX_CHUNK_BYTES})")
                chunks += 1
            if op == _OP_FOOTER:
                f.seek(body)
                footer = f.read(length)
                summary_start = struct.unpack_from("<Q", footer)[0] if length >= 8 else 0
                if summary_start and summary_start not in starts:
                    return McapLayout(size, pos, chunks, False,
                                      f"footer's summary offset {summary_start} is not a record start")
                end = body + length
                if f.read(8) != MCAP_MAGIC or end + 8 != size:
                    return McapLayout(size, end, chunks, False, "bad end magic after the footer")
                return McapLayout(size, end + 8, chunks, True, None)
            starts.add(pos)
            pos = body + length
            f.seek(pos)


def check_mcap(path: str | Path) -> McapLayout:
    """:func:`scan_mcap`, raising CorruptLog (one line, naming the offset and what a readable
    prefix holds) when the file is not well formed."""
    layout = scan_mcap(path)
    if layout.error is not None:
        prefix = (f"; the first {layout.complete_end} bytes ({layout.chunks} chunks) are intact (hexpath plan --recover reads them)"
                  if layout.chunks else "")
        raise CorruptLog(path, layout.error + prefix)
    return layout


def write_readable_prefix(path: str | Path, out: str | Path) -> McapLayout:
    """Write to ``out`` the readable prefix of a damaged MCAP ``path``: its complete top-level
    records, closed with a Data End record, a footer without a summary and the end magic, so that
    readers scan it from the start. ``path`` is only read. Returns the scan of ``path``; raises
    CorruptLog when no chunk is complete (nothing to recover)."""
    layout = scan_mcap(path)
    if layout.chunks == 0 or layout.complete_end <= 8:
        raise CorruptLog(path, (layout.error or "no damage") + "; no complete chunk to recover")
    with open(path, "rb") as src, open(out, "xb") as dst:
        remaining = layout.complete_end
        while remaining:
            block = src.read(min(remaining, 1 << 20))
            dst.write(block)
            remaining -= len(block)
        dst.write(_HEAD.pack(_OP_DATA_END, 4) + b"\0\0\0\0")
        dst.write(_HEAD.pack(_OP_FOOTER, 20) + b"\0" * 20)
        dst.write(MCAP_MAGIC)
    return layout
