"""Reading robot logs: one reader over rosbags' ``AnyReader`` for every log format hexpath accepts.

Accepted inputs:

- a standalone ``.mcap`` file (ROS 2 profile, ``ros2msg`` or ``ros2idl`` schemas);
- a rosbag2 directory (``metadata.yaml`` + ``.db3`` or ``.mcap`` storage files), or a directory
  without ``metadata.yaml`` holding exactly one storage file;
- a bare rosbag2 ``.db3`` or ``.mcap`` storage file: rosbags opens storage files directly (topics
  and types come from the sqlite ``topics`` table / the MCAP channels), so a ``<name>.metadata.yaml``
  beside it is not needed and the input is never copied or modified;
- ROS 1 ``.bag`` files (v2.0); a bag whose record layout rosbags rejects (the ``AssertionError``
  of some 2010-era writers' index records) is read chunk by chunk by
  :class:`pipeline.ros1_chunks.Ros1ChunkReader`.

Messages come out of :meth:`LogReader.messages` as a one-pass iterator of :class:`LogMessage`
``(topic, msgtype, log_time_ns, msg)`` in log-time order. Message types are ROS 2 style names
(``sensor_msgs/msg/LaserScan``; ROS 1 types are normalised the same way by rosbags). Every failure
of rosbags (or of the fallback) while opening, iterating or deserialising becomes a one-line
:class:`~pipeline.errors.CorruptLog`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.highlevel import AnyReader

from .errors import AmbiguousTopic, CorruptLog, InputNotFound, TopicNotFound, UnsupportedInput
from .mcap_check import check_mcap
from .schema_check import schema_mismatch
from .ros1_chunks import Ros1ChunkReader
from .ros_mcap import typestore

#: Message kinds hexpath consumes, with the message types (ROS 2 names) that carry each.
KIND_TYPES: dict[str, tuple[str, ...]] = {
    "pointcloud": ("sensor_msgs/msg/PointCloud2",),
    "scan": ("sensor_msgs/msg/LaserScan",),
    "map": ("nav_msgs/msg/OccupancyGrid",),
    "tf": ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"),
    "odometry": ("nav_msgs/msg/Odometry",),
    "pose": ("geometry_msgs/msg/PoseStamped",),
}

#: File suffixes read as logs.
LOG_SUFFIXES = (".mcap", ".db3", ".bag")


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a log: name, message type and message count."""

    topic: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class LogMessage:
    """One deserialised message; ``log_time_ns`` is the recording time in integer nanoseconds."""

    topic: str
    msgtype: str
    log_time_ns: int
    msg: Any


def is_log_path(path: str | Path) -> bool:
    """True when ``path`` looks like a log hexpath reads (by suffix, or a rosbag2 directory)."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").exists() or any(p.glob("*.db3")) or any(p.glob("*.mcap"))
    return p.suffix.lower() in LOG_SUFFIXES


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    name = type(exc).__name__
    if isinstance(exc, AssertionError) and not text:
        # rosbags asserts on record layouts it does not expect (e.g. 2010-era ROS 1 index records)
        return "rosbags rejected the file's record layout (AssertionError): malformed or non-standard file"
    return f"{name}: {text}" if text else name


def _resolve(path: Path) -> Path:
    """The path to hand to rosbags: the input itself, or the single storage file of a bare directory."""
    if not path.exists():
        raise InputNotFound(path, "log")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return path
        storage = sorted(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
        if len(storage) == 1:
            return storage[0]
        raise UnsupportedInput(
            path, f"directory has no metadata.yaml and {len(storage)} storage files (.db3/.mcap)"
        )
    if path.suffix.lower() not in LOG_SUFFIXES:
        raise UnsupportedInput(path, f"not a log (expected {', '.join(LOG_SUFFIXES)} or a rosbag2 directory)")
    if path.stat().st_size == 0:
        raise CorruptLog(path, "file is empty (0 bytes)")
    return path


def _mcap_files(storage: Path) -> list[Path]:
    """The MCAP files rosbags will open for ``storage`` (a file or a rosbag2 directory)."""
    if storage.is_dir():
        return sorted(p for p in storage.iterdir() if p.suffix.lower() == ".mcap")
    return [storage] if storage.suffix.lower() == ".mcap" else []


class LogReader:
    """An open log. Use as a context manager::

        with LogReader(path) as log:
            scan_topic = log.find_topic("scan")
            for m in log.messages([scan_topic]):
                ...

    Raises InputNotFound, UnsupportedInput, or CorruptLog (on open).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._storage = _resolve(self.path)
        self._reader: AnyReader | None = None

    def __enter__(self) -> LogReader:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def open(self) -> None:
        """Open the log (reads its index / summary; no message data yet)."""
        if self._reader is not None:
            return
        # rosbags allocates each MCAP record's declared length before reading it: check them first
        for storage in _mcap_files(self._storage):
            check_mcap(storage)
        try:
            reader: AnyReader | Ros1ChunkReader = AnyReader([self._storage], default_typestore=typestore())
            reader.open()
        except AssertionError as exc:
            if self._storage.suffix.lower() != ".bag":
                raise CorruptLog(self.path, _one_line(exc)) from exc
            # rosbags asserts on index records of some early ROS 1 writers: read the chunks directly
            try:
                reader = Ros1ChunkReader(self._storage)
            except Exception as exc2:
                raise CorruptLog(self.path, f"{_one_line(exc)}; chunk-by-chunk fallback: {_one_line(exc2)}") from exc2
        except Exception as exc:  # rosbags raises many kinds (ReaderError, struct.error, KeyError, ...)
            raise CorruptLog(self.path, _one_line(exc)) from exc
        self._check_schemas(reader)
        self._reader = reader

    def _check_schemas(self, reader: AnyReader | Ros1ChunkReader) -> None:
        """CorruptLog when a consumed topic's stored definition lacks a standard field."""
        fielddefs = getattr(getattr(reader, "typestore", None), "fielddefs", None)
        if fielddefs is None:
            return
        consumed = {t for types in KIND_TYPES.values() for t in types}
        for c in reader.connections:
            if c.msgtype in consumed:
                problem = schema_mismatch(fielddefs, typestore().fielddefs, c.msgtype)
                if problem:
                    reader.close()
                    raise CorruptLog(self.path, f"topic {c.topic}: the log's {c.msgtype} definition differs from ROS 2's ({problem})")

    def close(self) -> None:
        if self._reader is not None:
            reader, self._reader = self._reader, None
            try:
                reader.close()
            except Exception:  # closing a half-broken file must not mask the real error
                pass

    @property
    def _r(self) -> AnyReader | Ros1ChunkReader:
        if self._reader is None:
            self.open()
        assert self._reader is not None
        return self._reader

    @property
    def start_time_ns(self) -> int:
        return int(self._r.start_time)

    @property
    def end_time_ns(self) -> int:
        return int(self._r.end_time)

    def topics(self) -> list[TopicInfo]:
        """Every topic with its type and message count, sorted by topic name."""
        counts: dict[tuple[str, str], int] = {}
        for c in self._r.connections:
            key = (c.topic, c.msgtype)
            counts[key] = counts.get(key, 0) + int(c.msgcount)
        return [TopicInfo(t, ty, n) for (t, ty), n in sorted(counts.items())]

    def _available(self) -> list[tuple[str, str]]:
        return [(t.topic, t.msgtype) for t in self.topics()]

    def find_topics(self, kind: str) -> list[TopicInfo]:
        """All topics carrying message kind ``kind`` (a key of KIND_TYPES) that hold messages."""
        types = KIND_TYPES[kind]
        return [t for t in self.topics() if t.msgtype in types and t.count > 0]

    def find_topic(self, kind: str, requested: str | None = None) -> str:
        """The topic to read for ``kind``: ``requested`` if given (it must exist with a matching
        type), else the only topic of that kind.

        Raises TopicNotFound (listing every topic and type) or AmbiguousTopic.
        """
        types = KIND_TYPES[kind]
        if requested is not None:
            for t in self.topics():
                if t.topic == requested and t.msgtype in types:
                    return t.topic
            raise TopicNotFound(requested, self._available(), kind=" or ".join(types))
        found = self.find_topics(kind)
        if not found:
            raise TopicNotFound("", self._available(), kind=" or ".join(types))
        if len(found) > 1:
            raise AmbiguousTopic(" or ".join(types), [(t.topic, t.msgtype) for t in found])
        return found[0].topic

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
        """One pass over the log's messages in log-time order, deserialised.

        ``topics`` restricts the pass to those topics (unknown names are ignored: use
        :meth:`find_topic` to validate). Raises CorruptLog when reading or decoding fails.
        """
        reader = self._r
        wanted = None if topics is None else set(topics)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if wanted is not None and not conns:
            return
        it = reader.messages(connections=conns)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception as exc:
                raise CorruptLog(self.path, _one_line(exc)) from exc
            conn, log_time_ns, raw = item
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise CorruptLog(
                    self.path, f"cannot decode a {conn.msgtype} message on {conn.topic}: {_one_line(exc)}"
                ) from exc
            yield LogMessage(conn.topic, conn.msgtype, int(log_time_ns), msg)


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
    """Open ``path``, yield its messages (optionally only ``topics``) once, close it."""
    with LogReader(path) as log:
        yield from log.messages(topics)
