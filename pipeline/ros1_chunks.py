"""A minimal ROS 1 bag (v2.0) reader that walks the chunks directly, ignoring the index data.

Used only as a fallback when rosbags rejects a bag's record layout: some early (2010) rosbag
writers stored index-data entries of 20 bytes instead of 12, which rosbags asserts on. The bag
header gives the index position; the index section holds the connection records and the chunk-info
records (chunk positions, per-connection counts, time range); each chunk (``none`` or ``bz2``)
holds the message-data records. Message types come from the bag's own definitions; the pre-Groovy
``roslib/Header`` is aliased to ``std_msgs/msg/Header`` (it was renamed, not changed).

It offers the subset of rosbags' ``AnyReader`` that :class:`pipeline.sources.LogReader` uses.
Messages are yielded chunk by chunk (chunks in start-time order), sorted by time within a chunk.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype

_MAGIC = b"#ROSBAG V2.0\n"
_OP_MSG, _OP_CHUNK, _OP_CONN, _OP_CHUNK_INFO = 2, 5, 7, 6


class Ros1FormatError(ValueError):
    """The bag's records are not readable even chunk by chunk."""


@dataclass(frozen=True)
class Ros1Connection:
    id: int
    topic: str
    msgtype: str
    msgdef: str
    msgcount: int


def _fields(header: bytes) -> dict[str, bytes]:
    out, i = {}, 0
    while i < len(header):
        (n,) = struct.unpack_from("<I", header, i)
        key, _, value = header[i + 4 : i + 4 + n].partition(b"=")
        out[key.decode("ascii", "replace")] = value
        i += 4 + n
    return out


def _record(buf: bytes | memoryview, pos: int) -> tuple[dict[str, bytes], bytes | memoryview, int]:
    """The record at ``pos``: (header fields, data, next position)."""
    if pos + 8 > len(buf):
        raise Ros1FormatError(f"truncated record at byte {pos}")
    (hlen,) = struct.unpack_from("<I", buf, pos)
    header = _fields(bytes(buf[pos + 4 : pos + 4 + hlen]))
    pos += 4 + hlen
    (dlen,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + dlen
    if end > len(buf) or "op" not in header:
        raise Ros1FormatError(f"malformed record at byte {pos}")
    return header, buf[pos + 4 : end], end


def _time(v: bytes) -> int:
    sec, nsec = struct.unpack("<II", v)
    return sec * 1_000_000_000 + nsec


class Ros1ChunkReader:
    """Reads every message of a ROS 1 bag from its chunks. Raises Ros1FormatError."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._data = memoryview(self.path.read_bytes())
        if bytes(self._data[: len(_MAGIC)]) != _MAGIC:
            raise Ros1FormatError("not a ROS 1 v2.0 bag")
        header, _, _ = _record(self._data, len(_MAGIC))
        pos = struct.unpack("<Q", header["index_pos"])[0]
        conns: dict[int, tuple[str, str, str]] = {}
        counts: dict[int, int] = {}
        self._chunks: list[tuple[int, int, int]] = []  # (start time, end time, position)
        while pos < len(self._data):
            h, d, pos = _record(self._data, pos)
            op = h["op"][0]
            if op == _OP_CONN:
                c = _fields(bytes(d))
                conns[struct.unpack("<I", h["conn"])[0]] = (
                    h["topic"].decode(), normalize_msgtype(c["type"].decode()), c["message_definition"].decode()
                )
            elif op == _OP_CHUNK_INFO:
                self._chunks.append((_time(h["start_time"]), _time(h["end_time"]), struct.unpack("<Q", h["chunk_pos"])[0]))
                for k in range(struct.unpack("<I", h["count"])[0]):
                    cid, n = struct.unpack_from("<II", d, 8 * k)
                    counts[cid] = counts.get(cid, 0) + n
        self._chunks.sort()
        self.connections = [Ros1Connection(cid, t, ty, md, counts.get(cid, 0)) for cid, (t, ty, md) in sorted(conns.items())]
        types: dict[str, Any] = {}
        for c in self.connections:
            types.update(get_types_from_msg(c.msgdef, c.msgtype))
        if "roslib/msg/Header" in types:
            types.setdefault("std_msgs/msg/Header", types["roslib/msg/Header"])
        self._typestore = get_typestore(Stores.EMPTY)
        self._typestore.register(types)

    @property
    def start_time(self) -> int:
        return self._chunks[0][0] if self._chunks else 0

    @property
    def end_time(self) -> int:
        return self._chunks[-1][1] + 1 if self._chunks else 0

    def messages(self, connections: Collection[Ros1Connection] = ()) -> Iterator[tuple[Ros1Connection, int, bytes]]:
        wanted = {c.id: c for c in (connections or self.connections)}
        for _, _, chunk_pos in self._chunks:
            h, d, _ = _record(self._data, chunk_pos)
            compression = h.get("compression", b"none").decode()
            if compression == "none":
                body: bytes | memoryview = d
            elif compression == "bz2":
                body = bz2.decompress(d)
            else:
                raise Ros1FormatError(f"chunk compression {compression!r} is not supported by the fallback reader")
            found = []
            pos = 0
            while pos < len(body):
                rh, rd, pos = _record(body, pos)
                if rh["op"][0] == _OP_MSG:
                    cid = struct.unpack("<I", rh["conn"])[0]
                    if cid in wanted:
                        found.append((_time(rh["time"]), cid, bytes(rd)))
            found.sort(key=lambda m: m[0])
            for t, cid, raw in found:
                yield wanted[cid], t, raw

    def deserialize(self, raw: bytes, msgtype: str) -> object:
        return self._typestore.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        self._data.release()
