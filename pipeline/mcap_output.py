"""The output MCAP: every input message unchanged plus the plan's topics and a ``hexpath`` record.

``MCAPOutput(path, input_path, force=...)`` opens the output atomically (pipeline.atomic); each
``add_plan(result, log_time_ns)`` first copies the input messages logged up to that time, then
writes the plan topics, so the file stays in log-time order and memory stays bounded (the input is
streamed once, never loaded). ``close()`` copies the rest, writes the metadata record and renames
the file into place; an exception inside ``with MCAPOutput(...)`` (or ``abort()``) leaves nothing.

Input handling:

* MCAP: schemas, channels (with their metadata), messages (log/publish time, sequence, bytes),
  attachments and metadata records are copied raw through the mcap reader;
* rosbag2 (.db3 or a bag directory): read with rosbags ``AnyReader``; CDR bytes are copied, the
  schema is the full ros2msg text from the reader's typestore, QoS comes from the bag;
* ROS 1 .bag: messages are converted to ROS 2 CDR the way ``rosbags-convert`` does it
  (``ros1_to_cdr`` when the wire format is the same, else deserialise, migrate the ROS 1 header,
  serialise); latched ROS 1 topics get transient-local QoS.

An input that is itself a hexpath output (its ``/hexpath/*`` topics and ``hexpath`` metadata
record) has those replaced by the new plan's rather than duplicated; everything else is kept.

Topics written (frame ``map``, header stamp = the plan's log time): ``/hexpath/path`` and
``/hexpath/grid_path`` (``nav_msgs/msg/Path``: smooth-path samples with yaw quaternions, grid-path
cell centres; empty unless the plan succeeded), ``/hexpath/hex_grid`` and ``/hexpath/search``
(``visualization_msgs/msg/MarkerArray``; each array starts with a DELETEALL so a replayed plan
replaces the previous one). All four are latched (transient-local QoS).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import ExitStack
from functools import partial
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType

from hexgrid import HexGrid
from planner.results import PlanResult, TraceState

from .atomic import CloseOrAbort, atomic_output, discard
from .errors import CorruptLog, InputNotFound, UnsupportedInput
from .hexdraw import class_colour, grid_classes, hex_triangles, trace_classes
from .ros_mcap import LATCHED_QOS, RosMcapWriter, typestore

__all__ = [
    "GRID_PATH_TOPIC",
    "HEX_GRID_TOPIC",
    "METADATA_NAME",
    "PATH_TOPIC",
    "SEARCH_TOPIC",
    "MCAPOutput",
    "file_sha256",
    "package_versions",
]

PATH_TOPIC = "/hexpath/path"
GRID_PATH_TOPIC = "/hexpath/grid_path"
HEX_GRID_TOPIC = "/hexpath/hex_grid"
SEARCH_TOPIC = "/hexpath/search"
METADATA_NAME = "hexpath"
FRAME_ID = "map"

_OWN_TOPICS = frozenset({PATH_TOPIC, GRID_PATH_TOPIC, HEX_GRID_TOPIC, SEARCH_TOPIC})
_PATH_TYPE = "nav_msgs/msg/Path"
_MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"

#: One streamed input message: (log_time_ns, output channel id, publish_time_ns, sequence, data).
_Record = tuple[int, int, int, int, bytes]


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file, or of a directory's files in name order (a rosbag2 folder)."""
    p = Path(path)
    h = hashlib.sha256()
    files = sorted(x for x in p.rglob("*") if x.is_file()) if p.is_dir() else [p]
    for f in files:
        with open(f, "rb") as fh:
            for block in iter(partial(fh.read, 1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that shape the output."""
    out = {"python": sys.version.split()[0]}
    for name in ("hexpath", "numpy", "mcap", "rosbags", "rerun-sdk", "opencv-python-headless"):
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


# --- reading the input ---------------------------------------------------------------------------


def _mcap_records(stream, writer: RosMcapWriter) -> Iterator[_Record]:
    """Copy an MCAP's schemas, channels, attachments and metadata into ``writer`` now and return
    an iterator over its messages in log-time order, raw."""
    reader = make_reader(stream)
    raw = writer.raw
    schema_ids: dict[int, int] = {0: 0}
    channel_ids: dict[int, int] = {}

    def channel_id(channel, schema) -> int | None:
        if channel.topic in _OWN_TOPICS:
            return None
        if channel.id not in channel_ids:
            if channel.schema_id not in schema_ids:
                schema_ids[channel.schema_id] = raw.register_schema(
                    name=schema.name, encoding=schema.encoding, data=schema.data
                )
            channel_ids[channel.id] = raw.register_channel(
                topic=channel.topic,
                message_encoding=channel.message_encoding,
                schema_id=schema_ids[channel.schema_id],
                metadata=dict(channel.metadata),
            )
        return channel_ids[channel.id]

    summary = reader.get_summary()
    if summary is not None:  # register every channel, also those without messages, in id order
        for cid in sorted(summary.channels):
            ch = summary.channels[cid]
            channel_id(ch, summary.schemas.get(ch.schema_id))
    for att in reader.iter_attachments():
        raw.add_attachment(
            create_time=att.create_time, log_time=att.log_time, name=att.name,
            media_type=att.media_type, data=att.data,
        )
    for md in reader.iter_metadata():
        if md.name != METADATA_NAME:
            raw.add_metadata(name=md.name, data=dict(md.metadata))

    def records() -> Iterator[_Record]:
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            cid = channel_id(channel, schema)
            if cid is not None:
                yield (message.log_time, cid, message.publish_time, message.sequence, message.data)

    return records()


def _qos_metadata(conn) -> dict[str, str]:
    from rosbags.interfaces import ConnectionExtRosbag1
    from rosbags.rosbag2.metadata import dump_qos_v8

    ext = conn.ext
    if isinstance(ext, ConnectionExtRosbag1):
        return {"offered_qos_profiles": LATCHED_QOS} if ext.latching else {}
    profiles = list(getattr(ext, "offered_qos_profiles", []) or [])
    return {"offered_qos_profiles": dump_qos_v8(profiles)} if profiles else {}


class _Ros1Conversion:
    """ROS 1 -> ROS 2 CDR for one open ROS 1 reader, as rosbags-convert does it: the reader's
    ROS 1 definitions with the ROS 2 std_msgs/Header (no ``seq``) and the tf -> tf2 rename."""

    def __init__(self, reader) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._reader = reader
        self._cache: dict[str, object] = {}
        self.store = get_typestore(Stores.EMPTY)
        header = get_typestore(Stores.ROS2_HUMBLE).fielddefs["std_msgs/msg/Header"]
        self.store.register({**reader.typestore.fielddefs, "std_msgs/msg/Header": header})

    def route(self, msgtype: str) -> tuple[str, Callable[[bytes], bytes]]:
        """(ROS 2 type name, converter of ROS 1 bytes to CDR bytes) for a ROS 1 message type."""
        from rosbags.convert.converter import STATIC_MSGTYPE_RENAMES, is_same_wireformat, migrate_bytes
        from rosbags.typesys import get_types_from_msg

        src = self._reader.typestore
        dst_type = STATIC_MSGTYPE_RENAMES.get(msgtype, msgtype)
        if dst_type not in self.store.fielddefs:
            typs = get_types_from_msg(src.generate_msgdef(msgtype, ros_version=2)[0], dst_type)
            typs.pop("std_msgs/msg/Header", None)
            self.store.register(typs)
        dst = self.store
        if is_same_wireformat(src, dst, msgtype, dst_type):
            return dst_type, lambda data: bytes(dst.ros1_to_cdr(data, dst_type))
        cache = self._cache
        return dst_type, lambda data: bytes(
            migrate_bytes(src, dst, msgtype, dst_type, cache, data, src_is2=False, dst_is2=True)
        )


def _rosbags_records(path: Path, writer: RosMcapWriter, stack: ExitStack) -> Iterator[_Record]:
    """Open a rosbag2 / ROS 1 log, register its channels now and return an iterator over its
    messages as CDR."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    reader = stack.enter_context(AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)))
    ros1 = None if reader.is2 else _Ros1Conversion(reader)
    raw = writer.raw
    schemas: dict[str, int] = {}
    routes: dict[tuple[int, int], tuple[int, Callable[[bytes], bytes]]] = {}
    connections = sorted((c for c in reader.connections if c.topic not in _OWN_TOPICS),
                         key=lambda c: (c.topic, c.id))
    for conn in connections:
        if reader.is2:
            fmt = getattr(conn.ext, "serialization_format", "cdr")
            if fmt != "cdr":
                raise UnsupportedInput(path, f"topic {conn.topic} uses serialization {fmt!r}")
            msgtype, store, convert = conn.msgtype, reader.typestore, bytes
        else:
            store = ros1.store
            msgtype, convert = ros1.route(conn.msgtype)
        if msgtype not in schemas:
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            schemas[msgtype] = raw.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
        cid = raw.register_channel(
            topic=conn.topic, message_encoding="cdr", schema_id=schemas[msgtype],
            metadata=_qos_metadata(conn),
        )
        routes[(id(conn.owner), conn.id)] = (cid, convert)

    def records() -> Iterator[_Record]:
        sequence: dict[int, int] = {}
        for conn, timestamp, data in reader.messages(connections=connections):
            cid, convert = routes[(id(conn.owner), conn.id)]
            seq = sequence.get(cid, 0)
            sequence[cid] = seq + 1
            yield (timestamp, cid, timestamp, seq, convert(data))

    return records()


def _is_mcap_file(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == b"\x89MCAP0\r\n"


def _input_compression(path: Path | None) -> CompressionType:
    """The chunk compression of an MCAP input (its first chunk's); zstd for anything else."""
    if path is None or not path.is_file() or not _is_mcap_file(path):
        return CompressionType.ZSTD
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # unreadable summary: the copy itself reports the problem
        return CompressionType.ZSTD
    chunks = [] if summary is None else summary.chunk_indexes
    names = {"": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
    return names.get(chunks[0].compression, CompressionType.ZSTD) if chunks else CompressionType.ZSTD


# --- building the plan's messages ---------------------------------------------------------------


def _msg(msgtype: str, **fields):
    return typestore().types[msgtype](**fields)


def _header(log_time_ns: int):
    sec, nsec = divmod(int(log_time_ns), 1_000_000_000)
    return _msg("std_msgs/msg/Header", stamp=_msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec),
                frame_id=FRAME_ID)


def _pose(x: float, y: float, yaw: float, z: float = 0.0):
    return _msg(
        "geometry_msgs/msg/Pose",
        position=_msg("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z)),
        orientation=_msg("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2),
                         w=math.cos(yaw / 2)),
    )


def _path_msg(log_time_ns: int, x: np.ndarray, y: np.ndarray, yaw: np.ndarray):
    header = _header(log_time_ns)
    poses = [
        _msg("geometry_msgs/msg/PoseStamped", header=header, pose=_pose(xi, yi, ti))
        for xi, yi, ti in zip(x.tolist(), y.tolist(), yaw.tolist())
    ]
    return _msg(_PATH_TYPE, header=header, poses=poses)


def _grid_path_arrays(result: PlanResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    path = result.search.path if result.search is not None else None
    if path is None or len(path.cells) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    xy = result.grid.layout.cell_to_world(path.cells)
    dirs = np.asarray(path.directions, dtype=np.int64)
    # heading of each cell = direction of the step into it (the first cell takes the first step's)
    heading = np.concatenate([dirs[:1], dirs]) if len(dirs) else np.zeros(1, dtype=np.int64)
    yaw = np.asarray(result.grid.layout.direction_angle(heading), dtype=float).reshape(-1)
    return xy[:, 0], xy[:, 1], yaw


_MARKER_DEFAULTS: dict[str, Any] | None = None

#: A marker without its points, and the points (N, 3) float64 that go into it.
_MarkerSpec = tuple[Any, np.ndarray]


def _marker(log_time_ns: int, ns: str, kind: str, rgb: tuple[int, int, int], *,
            points: np.ndarray | None = None, scale=(1.0, 1.0, 1.0), pose=None, alpha: float = 1.0,
            action: str = "ADD") -> _MarkerSpec:
    """A visualization_msgs/Marker; ``kind`` is a Marker constant name (TRIANGLE_LIST, ...)."""
    global _MARKER_DEFAULTS
    mtype = typestore().types["visualization_msgs/msg/Marker"]
    if _MARKER_DEFAULTS is None:
        from rosbags.convert.converter import default_message

        base = default_message(typestore(), "visualization_msgs/msg/Marker")
        _MARKER_DEFAULTS = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    fields = dict(_MARKER_DEFAULTS)
    fields.update(
        header=_header(log_time_ns), ns=ns, id=0, type=getattr(mtype, kind),
        action=getattr(mtype, action), pose=pose if pose is not None else _pose(0.0, 0.0, 0.0),
        scale=_msg("geometry_msgs/msg/Vector3", x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
        color=_msg("std_msgs/msg/ColorRGBA", r=rgb[0] / 255, g=rgb[1] / 255, b=rgb[2] / 255, a=alpha),
        frame_locked=False,
        points=[],
    )
    pts = np.zeros((0, 3)) if points is None else np.asarray(points, dtype="<f8").reshape(-1, 3)
    return mtype(**fields), pts


def _sentinel(i: int) -> tuple[float, float, float]:
    return (-1.234567890123e301, float(i), 9.87654321e-299)


def _markers_cdr(specs: list[_MarkerSpec]) -> bytes:
    """CDR of a MarkerArray whose markers carry large point lists, without one Python object per
    point: serialise the array with one sentinel point per marker, then splice each marker's
    points (N x 3 little-endian float64) in place of its sentinel and patch the sequence count.

    Exact because a point is 24 bytes (a multiple of 8): replacing one point by N shifts the rest
    by 24(N-1) bytes and keeps every later field's CDR alignment; the padding between a sequence
    count and its first point does not depend on N.
    """
    point = typestore().types["geometry_msgs/msg/Point"]
    msgs = [dataclasses.replace(m, points=[point(*_sentinel(i))]) for i, (m, _) in enumerate(specs)]
    data = bytes(typestore().serialize_cdr(_msg(_MARKERS_TYPE, markers=msgs), _MARKERS_TYPE))
    out, pos = [], 0
    for i, (_, pts) in enumerate(specs):
        at = data.index(np.array(_sentinel(i), dtype="<f8").tobytes(), pos)
        one = (1).to_bytes(4, "little")
        count_at = at - 4 if data[at - 4:at] == one else at - 8  # no padding, or 4 zero bytes
        if data[count_at:count_at + 4] != one:
            raise AssertionError("marker points sequence not found in its CDR")  # a rosbags change
        out += [data[pos:count_at], len(pts).to_bytes(4, "little"), data[count_at + 4:at], pts.tobytes()]
        pos = at + 24
    out.append(data[pos:])
    return b"".join(out)


def _class_markers(log_time_ns: int, grid: HexGrid, cells: np.ndarray, codes: np.ndarray,
                   prefix: str, z: float) -> list[_MarkerSpec]:
    """One TRIANGLE_LIST marker of filled hexagons per class code present, in code order."""
    out = []
    for code in np.unique(codes):
        tri = hex_triangles(grid.layout, cells[codes == code])
        pts = np.column_stack([tri, np.full(len(tri), z)])
        name = TraceState(code).name.lower() if code < len(TraceState) else "unknown"
        out.append(_marker(log_time_ns, f"{prefix}/{name}", "TRIANGLE_LIST", class_colour(int(code)),
                           points=pts))
    return out


def _delete_all(log_time_ns: int) -> _MarkerSpec:
    return _marker(log_time_ns, "", "ARROW", (0, 0, 0), action="DELETEALL")


def _hex_grid_cdr(log_time_ns: int, grid: HexGrid) -> bytes:
    cells, codes = grid_classes(grid)
    return _markers_cdr([_delete_all(log_time_ns), *_class_markers(log_time_ns, grid, cells, codes, "hex", 0.0)])


def _search_cdr(log_time_ns: int, result: PlanResult) -> bytes:
    grid = result.grid
    r_c = grid.layout.r_c
    markers = [_delete_all(log_time_ns)]
    trace = result.search.trace if result.search is not None else None
    if trace is not None:
        cells, codes = trace_classes(grid, trace)
        interesting = (codes != TraceState.FREE) & (codes != TraceState.OCCUPIED)  # on /hex_grid
        markers += _class_markers(log_time_ns, grid, cells[interesting], codes[interesting], "search", 0.01)
        if len(trace.arrows):
            ends = grid.layout.cell_to_world(np.asarray(trace.arrows).reshape(-1, 2))
            pts = np.column_stack([ends, np.full(len(ends), 0.02)])
            markers.append(_marker(log_time_ns, "search/parents", "LINE_LIST", (90, 90, 90),
                                   points=pts, scale=(0.05 * r_c, 0, 0)))
    gx, gy, _ = _grid_path_arrays(result)
    if len(gx):
        pts = np.column_stack([gx, gy, np.full(len(gx), 0.03)])
        markers.append(_marker(log_time_ns, "grid_path", "LINE_STRIP", (0, 0, 0), points=pts,
                               scale=(0.15 * r_c, 0, 0)))
    for ns, ep, state in (("start", result.start, TraceState.START), ("goal", result.goal, TraceState.TARGET)):
        if ep is None:
            continue
        if ep.pose is not None:
            x, y = ep.pose.x, ep.pose.y
        else:
            x, y = grid.layout.cell_to_world(np.array([ep.cell]))[0]
        if ep.pose is not None and ep.pose.yaw is not None:
            yaw = ep.pose.yaw
        elif ep.direction is not None:
            yaw = float(grid.layout.direction_angle(ep.direction))
        else:
            yaw = 0.0
        markers.append(_marker(log_time_ns, ns, "ARROW", class_colour(state), pose=_pose(x, y, yaw, 0.05),
                               scale=(2.0 * r_c, 0.4 * r_c, 0.4 * r_c)))
    return _markers_cdr(markers)


# --- the writer ---------------------------------------------------------------------------------


class MCAPOutput(CloseOrAbort):
    """Streaming writer of the output MCAP (see the module docstring).

    Args:
        path: the output file; written beside itself under a temporary name and renamed on
            :meth:`close`.
        input_path: the input log (.mcap, rosbag2 .db3 or directory, ROS 1 .bag) or None (no
            messages to copy). Opened read-only.
        force: replace an existing output.
        config: the resolved config, stored as JSON in the ``hexpath`` metadata record.
        input_sha256: the input's hash when the caller already has it (else computed here).
        compression: chunk compression of the output; None: the input MCAP's (zstd for other
            inputs), so copying an uncompressed recording does not spend CPU on compression.

    Raises:
        OutputExists, OutputIsInput: see :func:`pipeline.atomic.atomic_output`.
        InputNotFound: ``input_path`` does not exist.
        UnsupportedInput: the input is not a log hexpath can copy.
        CorruptLog: the input cannot be read (also raised by :meth:`add_plan` / :meth:`close`
            when the damage is found part-way through).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        input_path: str | os.PathLike[str] | None = None,
        *,
        force: bool = False,
        config: Mapping[str, Any] | None = None,
        input_sha256: str | None = None,
        compression: CompressionType | None = None,
    ) -> None:
        self.path = Path(path)
        self.input_path = None if input_path is None else Path(input_path)
        self._config = dict(config or {})
        self._plans: list[dict[str, Any]] = []
        self._stack = ExitStack()
        try:
            inputs = [] if self.input_path is None else [self.input_path]
            if self.input_path is not None and not self.input_path.exists():
                raise InputNotFound(self.input_path)
            if compression is None:
                compression = _input_compression(self.input_path)
            stream = self._stack.enter_context(atomic_output(self.path, force=force, inputs=inputs))
            self._writer = RosMcapWriter(stream, compression=compression)
            self._pending: Iterator[_Record] = iter(())
            if self.input_path is not None:
                self._pending = self._open_input(self.input_path)
            # hashed only once the output and the input are known to be usable
            self._sha256 = (None if self.input_path is None
                            else input_sha256 or file_sha256(self.input_path))
            self._next: _Record | None = self._read_next()
            for topic, msgtype in ((PATH_TOPIC, _PATH_TYPE), (GRID_PATH_TOPIC, _PATH_TYPE),
                                   (HEX_GRID_TOPIC, _MARKERS_TYPE), (SEARCH_TOPIC, _MARKERS_TYPE)):
                self._writer.add_topic(topic, msgtype, latched=True)
        except BaseException:
            self._stack.__exit__(*sys.exc_info())
            raise
        self._closed = False

    def _open_input(self, path: Path) -> Iterator[_Record]:
        is_mcap = path.is_file() and _is_mcap_file(path)
        if not (is_mcap or path.is_dir() or path.suffix in (".db3", ".bag")):
            raise UnsupportedInput(path, "not an MCAP file, rosbag2 (.db3 / folder) or ROS 1 .bag")
        try:
            if is_mcap:
                return _mcap_records(self._stack.enter_context(open(path, "rb")), self._writer)
            return _rosbags_records(path, self._writer, self._stack)
        except UnsupportedInput:
            raise
        except Exception as exc:  # the readers raise their own errors (and asserts) on corrupt logs
            raise CorruptLog(path, f"{type(exc).__name__}: {exc}") from exc

    def _copy_until(self, log_time_ns: int | None) -> None:
        """Copy input messages with log time <= ``log_time_ns`` (all when None)."""
        raw = self._writer.raw
        rec = self._next
        while rec is not None and (log_time_ns is None or rec[0] <= log_time_ns):
            raw.add_message(channel_id=rec[1], log_time=rec[0], data=rec[4], publish_time=rec[2],
                            sequence=rec[3])
            rec = self._read_next()
        self._next = rec

    def _read_next(self) -> _Record | None:
        try:
            return next(self._pending, None)
        except Exception as exc:  # corruption found part-way through the input
            raise CorruptLog(self.input_path, f"{type(exc).__name__}: {exc}") from exc

    def add_plan(self, result: PlanResult, log_time_ns: int) -> None:
        """Write a plan's four topics at ``log_time_ns`` (after the input messages up to then)."""
        if self._closed:
            raise ValueError("MCAPOutput is closed")
        t = int(log_time_ns)
        self._copy_until(t)
        w = self._writer
        # A path is only published for a successful plan (a failed plan's partial results are
        # in the /hexpath/search markers); an empty Path tells a replay viewer there is none now.
        none = np.zeros(0)
        sp = result.smooth if result.ok else None
        smooth_xyyaw = (none, none, none) if sp is None else (np.asarray(sp.x), np.asarray(sp.y), np.asarray(sp.yaw))
        w.write(PATH_TOPIC, _path_msg(t, *smooth_xyyaw), t)
        grid_xyyaw = _grid_path_arrays(result) if result.ok else (none, none, none)
        w.write(GRID_PATH_TOPIC, _path_msg(t, *grid_xyyaw), t)
        w.write_cdr(HEX_GRID_TOPIC, _hex_grid_cdr(t, result.grid), t)
        w.write_cdr(SEARCH_TOPIC, _search_cdr(t, result), t)
        self._plans.append({
            "log_time_ns": t,
            "status": result.status.value,
            "certificate": None if result.certificate is None else result.certificate.as_dict(),
        })

    def _metadata(self) -> dict[str, str]:
        last = self._plans[-1] if self._plans else None
        return {
            "config": json.dumps(self._config, sort_keys=True, default=str),
            "versions": json.dumps(package_versions(), sort_keys=True),
            "input_path": "" if self.input_path is None else self.input_path.name,
            "input_sha256": self._sha256 or "",
            "certificate": json.dumps(None if last is None else last["certificate"], sort_keys=True),
            "plans": json.dumps(self._plans, sort_keys=True),
        }

    def close(self) -> None:
        """Copy the remaining input, write the metadata record and publish the file."""
        if self._closed:
            return
        self._closed = True
        try:
            self._copy_until(None)
            self._writer.add_metadata(METADATA_NAME, self._metadata())
            self._writer.finish()
        except BaseException:
            self._stack.__exit__(*sys.exc_info())
            raise
        self._stack.close()

    def abort(self) -> None:
        """Discard the output (nothing is left on disk)."""
        if self._closed:
            return
        self._closed = True
        discard(self._stack)
